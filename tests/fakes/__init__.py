"""Test doubles for the hardware: the host-built board firmware and a fake pyusb bus.

- :mod:`.firmware`: :class:`~.firmware.FirmwareBoard`, the real board program compiled for the host.
- :mod:`.usb_bus`: :class:`~.usb_bus.FakeUsbBus`, 0403:6001 devices with those boards behind them.

Used by the tests and ``benchmarks/bench_record.py``; not part of the installed package.
"""
