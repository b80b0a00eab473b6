"""What the machine has: memory available to a new allocation, on Linux, Windows and macOS
(used to refuse a transport problem that cannot fit, before it starts)."""
import ctypes
import os
import re
import subprocess
import sys


def available_memory():
    """Bytes a new allocation can get without swapping, or None when unknown."""
    try:
        if sys.platform.startswith("linux"):
            with open("/proc/meminfo") as fh:
                return parse_meminfo(fh.read())
        if sys.platform == "win32":
            return windows_available(ctypes.windll.kernel32)
        if sys.platform == "darwin":
            out = subprocess.run(["vm_stat"], capture_output=True, text=True, timeout=5).stdout
            return parse_vm_stat(out)
    except (OSError, ValueError, AttributeError, subprocess.SubprocessError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def parse_meminfo(text):
    """Linux: MemAvailable from /proc/meminfo (kB)."""
    m = re.search(r"^MemAvailable:\s+(\d+)\s*kB", text, re.M)
    if m is None:
        raise ValueError("no MemAvailable line")
    return int(m.group(1)) * 1024


class MEMORYSTATUSEX(ctypes.Structure):
    _fields_ = [("dwLength", ctypes.c_uint32), ("dwMemoryLoad", ctypes.c_uint32),
                ("ullTotalPhys", ctypes.c_uint64), ("ullAvailPhys", ctypes.c_uint64),
                ("ullTotalPageFile", ctypes.c_uint64), ("ullAvailPageFile", ctypes.c_uint64),
                ("ullTotalVirtual", ctypes.c_uint64), ("ullAvailVirtual", ctypes.c_uint64),
                ("ullAvailExtendedVirtual", ctypes.c_uint64)]


def windows_available(kernel32):
    """Windows: ullAvailPhys from GlobalMemoryStatusEx (kernel32 passed in, for tests)."""
    status = MEMORYSTATUSEX()
    status.dwLength = ctypes.sizeof(MEMORYSTATUSEX)
    if not kernel32.GlobalMemoryStatusEx(ctypes.byref(status)):
        raise OSError("GlobalMemoryStatusEx failed")
    return int(status.ullAvailPhys)


def parse_vm_stat(text):
    """macOS: free, inactive, speculative and purgeable pages from `vm_stat` (pages the
    system hands out without swapping), times its page size."""
    size = re.search(r"page size of (\d+) bytes", text)
    if size is None:
        raise ValueError("no page size in vm_stat output")
    pages = 0
    for name in ("Pages free", "Pages inactive", "Pages speculative", "Pages purgeable"):
        m = re.search(rf"^{name}:\s+(\d+)\.?", text, re.M)
        if m is not None:
            pages += int(m.group(1))
    if pages == 0:
        raise ValueError("no page counts in vm_stat output")
    return pages * int(size.group(1))
