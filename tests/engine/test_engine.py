"""Engine tests on the selected device (lavapipe here) with validation on."""
from __future__ import annotations

import struct
import subprocess
import sys

import numpy as np
import pytest

import vkfusion
from vkfusion import _native
from vkfusion.engine import Buffer, CommandStream, Kernel, VulkanError
from vkfusion.reference.engine import saxpy


def test_devices_lists_selected_device_with_limits():
    infos = vkfusion.devices()
    assert infos, "no devices"
    selected = [d for d in infos if d["selected"]]
    assert len(selected) == 1
    d = selected[0]
    assert d["rejected_reason"] is None
    for key in ("name", "type", "driver", "api_version"):
        assert d[key]
    assert d["limits"]["max_storage_buffer_range"] >= 2**27
    assert d["limits"]["max_compute_work_group_invocations"] >= 128
    assert d["heaps"] and all(h["size_bytes"] > 0 for h in d["heaps"])
    for other in infos:
        if not other["selected"]:
            assert other["rejected_reason"]


def test_bad_device_selector_is_value_error_and_process_stays_usable(ctx):
    with pytest.raises(ValueError, match="no-such-gpu"):
        vkfusion.devices("no-such-gpu")
    with pytest.raises(ValueError, match="matches no suitable device"):
        _native.Context(device="99")
    assert vkfusion.devices()[0]["name"]
    Buffer(ctx, 16).upload(np.zeros(4, np.float32))


def test_vulkan_error_is_runtime_error():
    assert issubclass(VulkanError, RuntimeError)
    assert vkfusion.VulkanError is VulkanError


@pytest.mark.parametrize("kind", ["device", "upload", "readback"])
@pytest.mark.parametrize("size", [1, 3, 4, 4097, 1 << 20])
def test_buffer_round_trip(ctx, kind, size):
    data = np.random.default_rng(size).integers(0, 256, size, dtype=np.uint8)
    buf = Buffer(ctx, size, kind, "round-trip")
    buf.upload(data)
    np.testing.assert_array_equal(buf.download(size), data)


def test_buffer_partial_upload_and_range_checks(ctx):
    buf = Buffer(ctx, 10, "device", "small")
    buf.upload(np.zeros(10, np.uint8))
    buf.upload(np.arange(3, dtype=np.uint8), offset=7)
    np.testing.assert_array_equal(buf.download(10), [0] * 7 + [0, 1, 2])
    with pytest.raises(ValueError, match="does not fit"):
        buf.upload(np.zeros(4, np.uint8), offset=7)
    with pytest.raises(ValueError, match="does not fit"):
        buf.download(11)


def test_buffer_limits_are_clear_errors(ctx):
    limit = ctx.selected["limits"]["max_storage_buffer_range"]
    with pytest.raises(ValueError, match="maxStorageBufferRange"):
        Buffer(ctx, limit + 1, "device", "too-big")
    with pytest.raises(ValueError, match="size must be > 0"):
        Buffer(ctx, 0)
    with pytest.raises(ValueError, match="memory kind"):
        Buffer(ctx, 4, "vram")
    Buffer(ctx, 4).upload(np.zeros(1, np.float32))


def _run_saxpy(ctx, a, x, y):
    kernel = Kernel(ctx, "engine_saxpy", 8)
    n = x.size
    bx, by = Buffer(ctx, max(4, x.nbytes), "upload", "x"), Buffer(ctx, max(4, y.nbytes), "device", "y")
    bx.upload(x)
    by.upload(y)
    stream = CommandStream(ctx)
    stream.begin()
    stream.begin_stage("saxpy")
    stream.dispatch_threads(kernel, [bx, by], struct.pack("<fI", a, n), n)
    stream.end_stage()
    stream.submit()
    stream.wait()
    return np.frombuffer(by.download(y.nbytes), np.float32), stream


@pytest.mark.parametrize("n", [1, 3, 63, 64, 65, 1000, 4097])
def test_saxpy_matches_reference(ctx, n):
    rng = np.random.default_rng(n)
    x = rng.standard_normal(n).astype(np.float32)
    y = rng.standard_normal(n).astype(np.float32)
    out, stream = _run_saxpy(ctx, 2.5, x, y)
    np.testing.assert_allclose(out, saxpy(2.5, x, y), rtol=1e-6, atol=1e-6)
    assert "saxpy" in stream.stage_ms and stream.stage_ms["saxpy"] >= 0.0


def test_many_dispatches_one_submission_with_barriers(ctx):
    kernel = Kernel(ctx, "engine_saxpy", 8)
    assert kernel.local_size == [64, 1, 1] and kernel.buffer_count == 2
    n = 777
    x = np.ones(n, np.float32)
    bx, by = Buffer(ctx, x.nbytes, "device"), Buffer(ctx, x.nbytes, "readback")
    bx.upload(x)
    stream = CommandStream(ctx)
    stream.begin()
    stream.fill(by, 0)
    for _ in range(100):
        stream.barrier()
        stream.dispatch_threads(kernel, [bx, by], struct.pack("<fI", 1.0, n), n)
    stream.submit()
    stream.wait()
    np.testing.assert_array_equal(np.frombuffer(by.download(x.nbytes), np.float32), np.full(n, 100.0, np.float32))


def test_copy_between_buffers(ctx):
    data = np.arange(1001, dtype=np.uint8)
    a, b = Buffer(ctx, 1001, "upload"), Buffer(ctx, 1001, "readback")
    a.upload(data)
    stream = CommandStream(ctx)
    stream.begin()
    stream.copy(a, b, 1001)
    stream.submit()
    stream.wait()
    np.testing.assert_array_equal(b.download(1001), data)


def test_invalid_spirv_is_value_error_and_process_stays_usable(ctx):
    with pytest.raises(ValueError, match="magic"):
        Kernel.from_spirv(ctx, "garbage", b"\x00" * 64)
    with pytest.raises(ValueError, match="multiple of 4"):
        Kernel.from_spirv(ctx, "odd", b"\x03\x02\x23\x07\x00")
    good = _native.shader_names()
    assert "engine_saxpy" in good
    with pytest.raises(ValueError, match="no shader named"):
        Kernel(ctx, "no_such_shader")
    x = np.ones(5, np.float32)
    out, _ = _run_saxpy(ctx, 1.0, x, x)
    np.testing.assert_array_equal(out, 2 * x)


def test_truncated_spirv_is_value_error(ctx, tmp_path, monkeypatch):
    words = _spirv_words(ctx)
    cut = (len(words) // 8) * 4
    with pytest.raises(ValueError, match="overruns|LocalSize|entry point"):
        Kernel.from_spirv(ctx, "truncated", words[:cut])


def _spirv_words(ctx) -> bytes:
    import subprocess as sp
    import tempfile
    import pathlib

    src = pathlib.Path(__file__).resolve().parents[2] / "shaders" / "engine_saxpy.comp"
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "k.spv"
        sp.run(["glslangValidator", "-V", "-o", str(out), str(src)], check=True, capture_output=True)
        return out.read_bytes()


def test_kernel_from_spirv_matches_library(ctx):
    kernel = Kernel.from_spirv(ctx, "engine_saxpy_file", _spirv_words(ctx), 8)
    assert kernel.local_size == [64, 1, 1]


def test_dispatch_argument_errors(ctx):
    kernel = Kernel(ctx, "engine_saxpy", 8)
    buf = Buffer(ctx, 64)
    stream = CommandStream(ctx)
    with pytest.raises(RuntimeError, match="outside begin"):
        stream.dispatch(kernel, [buf, buf], struct.pack("<fI", 1.0, 1))
    stream.begin()
    with pytest.raises(ValueError, match="takes 2 buffers"):
        stream.dispatch(kernel, [buf], struct.pack("<fI", 1.0, 1))
    with pytest.raises(ValueError, match="push-constant bytes"):
        stream.dispatch(kernel, [buf, buf], b"\x00" * 4)
    with pytest.raises(ValueError, match="push constants"):
        Kernel(ctx, "engine_saxpy", 6)
    stream.submit()
    stream.wait()


def test_fence_timeout_is_vulkan_error(ctx):
    kernel = Kernel(ctx, "engine_saxpy", 8)
    n = 65535 * 64
    big = Buffer(ctx, n * 4, "device")
    stream = CommandStream(ctx)
    stream.begin()
    for _ in range(40):
        stream.dispatch_threads(kernel, [big, big], struct.pack("<fI", 1.0, n), n)
        stream.barrier()
    stream.submit()
    with pytest.raises(VulkanError, match="timed out"):
        stream.wait(timeout_ns=1)
    stream.wait()
    assert not stream.in_flight


def test_validation_layer_reports_into_python():
    """A child process hands the driver a module whose SPIR-V version is newer than the API
    version allows; the layer's message must reach validation_messages()."""
    words = bytearray(_spirv_words(None))
    words[4:8] = (0x00010600).to_bytes(4, "little")
    code = (
        "import sys, vkfusion._native as n\n"
        "ctx = n.Context(validation=True)\n"
        "assert n.validation_messages() == []\n"
        "try:\n"
        "    n.Kernel.from_spirv(ctx, 'spirv16', sys.stdin.buffer.read(), 8)\n"
        "except Exception as exc:\n"
        "    print('raised', type(exc).__name__)\n"
        "print('messages', len(n.validation_messages()))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], input=bytes(words), capture_output=True, check=True)
    counts = [line for line in out.stdout.decode().splitlines() if line.startswith("messages")]
    assert counts and int(counts[0].split()[1]) >= 1, out.stdout.decode() + out.stderr.decode()


def test_allocated_bytes_follow_buffers(ctx):
    before = ctx.allocated_bytes
    buf = Buffer(ctx, 1 << 20, "device", "counted")
    assert ctx.allocated_bytes >= before + (1 << 20)
    del buf
    assert ctx.allocated_bytes == before
