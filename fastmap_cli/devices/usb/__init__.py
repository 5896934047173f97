"""USB access to the DLP-245PB boards (pyftdi over pyusb).

:mod:`.transport` is what the driver uses (with a byte trace on the ``fastmap.usb`` logger).
The fake 0403:6001 devices with the host build of the firmware behind them are test doubles:
``tests/fakes/usb_bus.py`` and ``tests/fakes/firmware.py``.
"""

from fastmap_cli.devices.usb.transport import FtdiTransport, TransportError, UsbDeviceInfo, list_devices

__all__ = ["FtdiTransport", "TransportError", "UsbDeviceInfo", "list_devices"]
