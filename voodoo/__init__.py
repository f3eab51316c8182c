"""voodoo: the physical Voodoo Doll (AS5048B encoders over I2C, calibration, streaming). Imports only kinematics."""
