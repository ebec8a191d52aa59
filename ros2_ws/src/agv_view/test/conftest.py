"""Every test process gets its own DDS domain; discovery stays on this host."""

from agv_common.testing import isolate_dds

isolate_dds()
