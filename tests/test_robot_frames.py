"""Frame sources: OpenCV cameras through a fake cv2, side-by-side split, preprocessing and
rectification, and simulator frames recorded and replayed bit for bit."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from PIL import Image

from stereo_sketch.robot.config import CameraSettings
from stereo_sketch.robot.frames import (
    EndOfFrames,
    FrameError,
    FrameRecorder,
    Preprocess,
    RecordedFrames,
    Rectification,
    SideBySideCamera,
    UsbStereoCameras,
    iter_frames,
    load_cv2,
    remap,
    to_grey,
)
from stereo_sketch.robot.sim_link import SimulatorLink
from tests.robot_fakes import FakeCv2


def bgr(value: tuple[int, int, int], h: int = 480, w: int = 640) -> NDArray[np.uint8]:
    img = np.empty((h, w, 3), dtype=np.uint8)
    img[...] = value
    return img


def test_usb_pair_grabs_both_before_retrieving_and_preprocesses() -> None:
    cv2 = FakeCv2({0: [bgr((255, 0, 0))], 1: [bgr((0, 0, 255))]})
    settings = CameraSettings(left=0, right=1, width=640, height=480, fps=30, fourcc="MJPG")
    cams = UsbStereoCameras(settings, cv2=cv2, clock=lambda: 12.5)
    frame = cams.read()
    assert cv2.log == ["grab 0", "grab 1", "retrieve 0", "retrieve 1"]
    assert cv2.captures[0].props[cv2.CAP_PROP_FRAME_WIDTH] == 640
    assert cv2.captures[1].props[cv2.CAP_PROP_FPS] == 30
    assert cv2.captures[0].props[cv2.CAP_PROP_FOURCC] == FakeCv2.VideoWriter_fourcc(*"MJPG")
    assert frame.left.shape == frame.right.shape == (240, 256)
    assert frame.left.dtype == np.uint8 and frame.left.flags.c_contiguous
    assert int(frame.left[0, 0]) == 29  # pure blue in BGR: 0.114 * 255
    assert int(frame.right[0, 0]) == 76  # pure red: 0.299 * 255
    assert frame.timestamp == 12.5 and frame.index == 0
    with pytest.raises(FrameError, match="left camera 0 returned no frame"):
        cams.read()  # the fake has no second frame
    cams.close()
    assert "release 0" in cv2.log and "release 1" in cv2.log


def test_camera_that_cannot_open_or_retrieve_is_a_frame_error() -> None:
    with pytest.raises(FrameError, match="right camera 1 cannot be opened"):
        UsbStereoCameras(CameraSettings(), cv2=FakeCv2({0: []}, unopenable={1}))
    cams = UsbStereoCameras(CameraSettings(), cv2=FakeCv2({0: [bgr((1, 2, 3))], 1: [None]}))
    with pytest.raises(FrameError, match="right camera 1 returned no frame"):
        cams.read()


def test_side_by_side_splits_halves_and_swaps() -> None:
    frame = np.zeros((240, 512, 3), dtype=np.uint8)
    frame[:, 256:] = 200
    for swap, left_value in ((False, 0), (True, 200)):
        cv2 = FakeCv2({"/dev/video4": [frame]})
        settings = CameraSettings(kind="side_by_side", device="/dev/video4", swap=swap)
        out = SideBySideCamera(settings, cv2=cv2).read()
        assert out.left.shape == (240, 256)
        assert int(out.left.max()) == left_value and int(out.right.max()) == 200 - left_value


def test_missing_opencv_says_how_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "cv2", None)
    with pytest.raises(FrameError, match=r"pip install 'stereo-sketch\[robot\]'"):
        load_cv2()
    with pytest.raises(FrameError, match="OpenCV"):
        UsbStereoCameras(CameraSettings())


def test_grey_resize_and_rectification(tmp_path: Path) -> None:
    assert to_grey(np.full((4, 4), 7, dtype=np.uint8)).tolist() == [[7] * 4] * 4
    with pytest.raises(FrameError, match="grey or BGR"):
        to_grey(np.zeros((4, 4, 2), dtype=np.uint8))
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, size=(240, 256), dtype=np.uint8)
    ys, xs = np.mgrid[0:240, 0:256].astype(np.float32)
    assert np.array_equal(remap(img, xs, ys), img)  # identity maps
    shifted = remap(img, xs + 3, ys)
    assert np.array_equal(shifted[:, :-3], img[:, 3:]) and not shifted[:, -3:].any()
    path = tmp_path / "calib.npz"
    np.savez(path, left_x=xs, left_y=ys, right_x=xs + 3, right_y=ys)
    pre = Preprocess(Rectification.load(path))
    left, right = pre(img, img)
    assert np.array_equal(left, img) and np.array_equal(right, shifted)
    np.savez(tmp_path / "bad.npz", left_x=xs)
    with pytest.raises(FrameError, match="lacks left_y, right_x, right_y"):
        Rectification.load(tmp_path / "bad.npz")
    np.savez(tmp_path / "small.npz", left_x=xs[:10], left_y=ys, right_x=xs, right_y=ys)
    with pytest.raises(FrameError, match="left_x has shape"):
        Rectification.load(tmp_path / "small.npz")


def test_simulator_frames_recorded_then_replayed_bit_for_bit(tmp_path: Path) -> None:
    link = SimulatorLink("open", seed=3)
    recorder = FrameRecorder(tmp_path / "rec")
    originals = []
    for i in range(5):
        link.base.drive(0.3, 0.3 if i < 3 else -0.3)
        frame = link.source.read()
        recorder.write(frame)
        originals.append(frame)
    recorder.close()
    replayed = list(iter_frames(RecordedFrames(tmp_path / "rec")))
    assert len(replayed) == 5
    for a, b in zip(originals, replayed, strict=True):
        assert np.array_equal(a.left, b.left) and np.array_equal(a.right, b.right)
        assert a.timestamp == b.timestamp and a.index == b.index
    assert not np.array_equal(originals[0].left, originals[4].left)  # the robot moved
    with pytest.raises(FrameError, match="already holds a recording"):
        FrameRecorder(tmp_path / "rec")


def test_replay_at_recorded_timestamps_waits_the_gaps(tmp_path: Path) -> None:
    link = SimulatorLink("open", seed=1)
    recorder = FrameRecorder(tmp_path / "rec")
    for _ in range(3):
        recorder.write(link.source.read())  # simulated times 0.0, 0.1, 0.2
    recorder.close()
    now = [100.0]
    waits: list[float] = []

    def sleep(s: float) -> None:
        waits.append(s)
        now[0] += s

    src = RecordedFrames(tmp_path / "rec", realtime=True, clock=lambda: now[0], sleep=sleep)
    stamps = [src.read().timestamp for _ in range(3)]
    assert stamps == pytest.approx([0.0, 0.1, 0.2])
    assert waits == pytest.approx([0.1, 0.1])
    with pytest.raises(EndOfFrames):
        src.read()


def test_folder_of_left_and_right_image_pairs(tmp_path: Path) -> None:
    for side, value in (("left", 10), ("right", 20)):
        (tmp_path / side).mkdir()
        for i in range(3):
            rgb = np.full((480, 640, 3), value + i, dtype=np.uint8)
            Image.fromarray(rgb).save(tmp_path / side / f"img{i:03d}.png")
    frames = list(iter_frames(RecordedFrames(tmp_path, fps=10.0)))
    assert [f.timestamp for f in frames] == pytest.approx([0.0, 0.1, 0.2])
    assert [int(f.left[0, 0]) for f in frames] == [10, 11, 12]
    assert [int(f.right[5, 5]) for f in frames] == [20, 21, 22]
    assert frames[0].left.shape == (240, 256)
    (tmp_path / "right" / "img001.png").unlink()
    with pytest.raises(FrameError, match="do not pair up"):
        RecordedFrames(tmp_path)
    with pytest.raises(FrameError, match="no such recording folder"):
        RecordedFrames(tmp_path / "missing")


def identity_maps() -> dict[str, NDArray[np.float32]]:
    ys, xs = np.mgrid[0:240, 0:256].astype(np.float32)
    return {"left_x": xs, "left_y": ys, "right_x": xs.copy(), "right_y": ys.copy()}


def save_maps(path: Path, maps: dict[str, NDArray[np.float32]], compressed: bool = False) -> None:
    save = np.savez_compressed if compressed else np.savez
    save(
        path,
        left_x=maps["left_x"],
        left_y=maps["left_y"],
        right_x=maps["right_x"],
        right_y=maps["right_y"],
    )


@pytest.mark.parametrize("compressed", [False, True])
def test_a_damaged_calibration_file_is_a_clear_error(tmp_path: Path, compressed: bool) -> None:
    """Truncations and flipped bytes in the zip headers, the directory and the data: each load
    either gives valid maps or a FrameError naming the file (a BadZipFile, zlib.error or
    NotImplementedError traceback before)."""
    good = tmp_path / "calib.npz"
    save_maps(good, identity_maps(), compressed)
    data = good.read_bytes()
    n = len(data)
    positions = sorted(
        set(range(0, 160, 3)) | set(range(n - 400, n, 3)) | set(range(160, n - 400, n // 40))
    )
    bad = tmp_path / "bad.npz"
    kinds: set[str] = set()
    for cut in (10, n // 2, n - 30):
        bad.write_bytes(data[:cut])
        with pytest.raises(FrameError, match=r"bad.npz: not a calibration file, or damaged") as e:
            Rectification.load(bad)
        kinds.add(str(e.value).split("(")[1].split(":")[0])
    for i in positions:
        damaged = bytearray(data)
        damaged[i] ^= 0xFF
        bad.write_bytes(bytes(damaged))
        try:
            Rectification.load(bad)
        except FrameError as exc:
            assert "bad.npz" in str(exc)
            kinds.add(str(exc).split("(")[1].split(":")[0] if "(" in str(exc) else "check")
    assert "BadZipFile" in kinds  # the traceback of the issue is now this message
    bad.write_bytes(b"PK\x03\x04" + b"\x00" * 100)
    with pytest.raises(FrameError, match="BadZipFile"):
        Rectification.load(bad)
    np.save(tmp_path / "one.npy", identity_maps()["left_x"])
    with pytest.raises(FrameError, match=r"a single \.npy array"):
        Rectification.load(tmp_path / "one.npy")


def test_calibration_maps_of_nan_or_mostly_outside_the_image_are_rejected(tmp_path: Path) -> None:
    maps = identity_maps()
    maps["right_y"] = np.full((240, 256), np.nan, dtype=np.float32)
    save_maps(tmp_path / "nan.npz", maps)
    with pytest.raises(FrameError, match="right_y has 61440 of 61440 values NaN or infinite"):
        Rectification.load(tmp_path / "nan.npz")
    maps = identity_maps()
    maps["left_x"][0, 0] = np.inf
    save_maps(tmp_path / "inf.npz", maps)
    with pytest.raises(FrameError, match="left_x has 1 of 61440"):
        Rectification.load(tmp_path / "inf.npz")
    maps = identity_maps()
    maps["left_x"] = maps["left_x"] * 4.0  # made for 1024 px wide images
    save_maps(tmp_path / "scale.npz", maps)
    with pytest.raises(FrameError, match=r"left_x/left_y sample only 25% of the image inside"):
        Rectification.load(tmp_path / "scale.npz")


def test_a_pair_of_different_sizes_or_a_tiny_image_is_rejected_by_every_source(
    tmp_path: Path,
) -> None:
    pre = Preprocess()
    with pytest.raises(FrameError, match="left image is 640x480 and right image 320x240"):
        pre(bgr((1, 2, 3)), bgr((1, 2, 3), 240, 320))
    with pytest.raises(FrameError, match="images of 1x1 are too small: at least 128x120"):
        pre(np.zeros((1, 1), np.uint8), np.zeros((1, 1), np.uint8))
    with pytest.raises(FrameError, match="left image: expected a grey or BGR image"):
        pre(np.zeros((0, 5), np.uint8), np.zeros((0, 5), np.uint8))
    assert pre(bgr((1, 2, 3), 120, 128), bgr((1, 2, 3), 120, 128))[0].shape == (240, 256)
    cv2 = FakeCv2({0: [bgr((255, 0, 0))], 1: [bgr((0, 0, 255), 240, 320)]})
    cams = UsbStereoCameras(CameraSettings(left=0, right=1), cv2=cv2)
    with pytest.raises(FrameError, match="left image is 640x480 and right image 320x240"):
        cams.read()
    side = SideBySideCamera(CameraSettings(device=0), cv2=FakeCv2({0: [bgr((9, 9, 9), 1, 2)]}))
    with pytest.raises(FrameError, match="images of 1x1 are too small"):
        side.read()
    for name in ("left", "right"):
        (tmp_path / "pairs" / name).mkdir(parents=True)
    Image.fromarray(np.zeros((240, 256), np.uint8)).save(tmp_path / "pairs" / "left" / "a.png")
    Image.fromarray(np.zeros((120, 128), np.uint8)).save(tmp_path / "pairs" / "right" / "a.png")
    with pytest.raises(FrameError, match="left image is 256x240 and right image 128x120"):
        RecordedFrames(tmp_path / "pairs").read()


def test_an_empty_recording_is_an_error(tmp_path: Path) -> None:
    FrameRecorder(tmp_path / "rec").close()  # a run that ended before its first frame
    with pytest.raises(FrameError, match="rec: the recording holds no frames"):
        RecordedFrames(tmp_path / "rec")
    for name in ("left", "right"):
        (tmp_path / "pairs" / name).mkdir(parents=True)
    with pytest.raises(FrameError, match="pairs: the recording holds no frames"):
        RecordedFrames(tmp_path / "pairs")
