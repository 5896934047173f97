"""USB access to the DLP-245PB boards (pyftdi over pyusb).

:mod:`.transport` is what the driver uses; :mod:`.fake_backend` and :mod:`.fake_firmware`
put the host build of the real firmware behind fake 0403:6001 devices.
"""

from fastmap_cli.devices.usb.transport import FtdiTransport, TransportError, UsbDeviceInfo, list_devices

__all__ = ["FtdiTransport", "TransportError", "UsbDeviceInfo", "list_devices"]
