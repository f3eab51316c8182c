"""voodoo: the physical Voodoo Doll (AS5048B encoders over I2C, calibration, streaming). Imports only kinematics.

Modules:

* :mod:`voodoo.as5048b`: the AS5048B driver over ``smbus2`` (one ``i2c_rdwr`` per sensor, several per ioctl where
  the adapter allows), TCA9548A mux channels, bus scans and the guarded OTP address programming.
* :mod:`voodoo.emulated_bus`: an emulated bus of AS5048Bs and TCA9548As behind the ``smbus2.SMBus`` methods, a
  whole emulated doll, and the I2C bus-time calculator.
* :mod:`voodoo.doll`: the TOML doll file, :class:`~voodoo.doll.Doll` (open, read -> :class:`~voodoo.doll.DollFrame`
  in kinematics conventions), the measured range as a :class:`kinematics.JointRange`.
* :mod:`voodoo.calibration`: the calibration loop (zero, signs, ranges).
* :mod:`voodoo.stream`: doll frames over a WebSocket (client, message format, station-side parser).

See ``docs/voodoo_doll.md``.
"""
