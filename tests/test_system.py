"""Available memory on each platform, from the system's own reports (the memory refusal of
transport.solve depends on it)."""
import ctypes

from displacement_interpolation.core import system

MEMINFO = """MemTotal:       24576000 kB
MemFree:         1234567 kB
MemAvailable:   20480000 kB
Buffers:          100000 kB
"""

# `vm_stat` on an Apple silicon Mac (16 KiB pages).
VM_STAT = """Mach Virtual Memory Statistics: (page size of 16384 bytes)
Pages free:                               12000.
Pages active:                            400000.
Pages inactive:                          300000.
Pages speculative:                         5000.
Pages throttled:                              0.
Pages wired down:                        150000.
Pages purgeable:                           2000.
"""


def test_linux_meminfo():
    assert system.parse_meminfo(MEMINFO) == 20480000 * 1024


def test_macos_vm_stat():
    assert system.parse_vm_stat(VM_STAT) == (12000 + 300000 + 5000 + 2000) * 16384
    assert system.parse_vm_stat(VM_STAT.replace("16384", "4096")) == (12000 + 300000 + 5000 + 2000) * 4096


def test_windows_global_memory_status():
    class Kernel32:
        def GlobalMemoryStatusEx(self, ref):
            status = ref._obj
            assert status.dwLength == ctypes.sizeof(system.MEMORYSTATUSEX) == 64  # as Windows requires
            status.ullAvailPhys = 7 * 2**30
            return 1

    assert system.windows_available(Kernel32()) == 7 * 2**30


def test_this_machine_reports_memory():
    have = system.available_memory()
    assert have is not None and 2**26 < have < 2**50
