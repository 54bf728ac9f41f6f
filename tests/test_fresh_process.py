"""A benchmark's child process: the environment that sets its CPU device count keeps every
other XLA flag (a user's, or the slow tests' optimisation level)."""

from __future__ import annotations

from benchmarks.fresh_process import with_cpu_devices


def test_the_device_count_is_replaced_and_every_other_flag_kept():
    parent = {"XLA_FLAGS": "--xla_backend_optimization_level=0 --xla_force_host_platform_device_count=4", "HOME": "/h"}
    env = with_cpu_devices(2, parent)
    assert env["XLA_FLAGS"] == "--xla_backend_optimization_level=0 --xla_force_host_platform_device_count=2"
    assert env["HOME"] == "/h" and parent["XLA_FLAGS"].endswith("=4")  # the parent's is left as it was


def test_no_count_leaves_jaxs_default_and_no_empty_flags():
    assert with_cpu_devices(None, {"XLA_FLAGS": "--xla_force_host_platform_device_count=4"}) == {}
    assert with_cpu_devices(None, {"XLA_FLAGS": "--a=1  --xla_force_host_platform_device_count=8"}) == {"XLA_FLAGS": "--a=1"}
    assert with_cpu_devices(3, {}) == {"XLA_FLAGS": "--xla_force_host_platform_device_count=3"}
    # A single-dash spelling (XLA reads it too) is replaced as well.
    assert with_cpu_devices(2, {"XLA_FLAGS": "-xla_force_host_platform_device_count=4"})["XLA_FLAGS"].count("device_count") == 1
