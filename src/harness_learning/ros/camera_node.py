"""camera_node: the thesis' binarisation camera (4.2.1) as a ROS service.

A thin adapter around :mod:`harness_learning.vision.clip_check`:

* subscribes ``/top_camera/image_raw`` (sensor_msgs/Image, any encoding cv_bridge turns into
  bgr8); the first image becomes the static (background) frame;
* serves ``~get_mask`` (harness_learning/GetMask, i.e. ``/camera_node/get_mask``): with
  ``new_static`` the next image after the request becomes the static frame first; the mask
  is computed from an image that arrived *after* the request (and after the new static
  frame), never from a stale one. ``success: false`` with a message when none arrives
  within ``timeout`` [s, wall time] or when the image's size differs from the static one;
* publishes each mask (mono8, 0/255, header of the frame it was made from) on ``~mask``.

Parameters (private, see config/camera.yaml): threshold, blur_kernel, blur_sigma,
opening_kernel, min_blob_area, timeout, clip_regions; ``~config_file`` names the YAML that
supplies the ones not set (default: the package's config/camera.yaml).
"""

from __future__ import annotations

import threading
import time
from dataclasses import fields

import numpy as np
import rospy
from sensor_msgs.msg import Image

from harness_learning.ros import convert
from harness_learning.srv import GetMask, GetMaskRequest, GetMaskResponse
from harness_learning.vision.clip_check import (
    DEFAULT_CONFIG,
    Binarizer,
    VisionConfig,
    load_camera_config,
)

IMAGE_TOPIC = "/top_camera/image_raw"
_POLL = 0.05  # [s] how often a waiting request checks for shutdown


def config_from_parameters() -> VisionConfig:
    """VisionConfig from the node's private parameters over ``~config_file``."""
    path = rospy.get_param("~config_file", str(DEFAULT_CONFIG))
    base = load_camera_config(path)
    data = {f.name: rospy.get_param("~" + f.name, getattr(base, f.name)) for f in fields(base)}
    if data["clip_regions"] is base.clip_regions:
        data["clip_regions"] = {name: vars(roi) for name, roi in base.clip_regions.items()}
    return VisionConfig.from_dict(data, source=f"camera_node parameters (over {path})")


class CameraNode:
    """Keeps the static frame and answers mask requests from fresh frames."""

    def __init__(self, config: VisionConfig, image_topic: str = IMAGE_TOPIC) -> None:
        self._config = config
        self._topic = image_topic
        self._frames = threading.Condition()  # guards _latest, _count, _static
        self._latest: Image | None = None
        self._count = 0  # images received so far
        self._static: Image | None = None  # the first image, or the one a request re-took
        self._binarizer: Binarizer | None = None
        self._binarizer_of: Image | None = None  # the static message _binarizer was built from
        self._request_lock = threading.Lock()  # one request at a time (Binarizer reuses buffers)
        self._mask_pub = rospy.Publisher("~mask", Image, queue_size=1)
        self._sub = rospy.Subscriber(image_topic, Image, self._on_image, queue_size=1,
                                     buff_size=2**24)
        self._service = rospy.Service("~get_mask", GetMask, self._on_get_mask)

    def _on_image(self, msg: Image) -> None:
        with self._frames:
            self._latest = msg
            self._count += 1
            if self._static is None:
                self._static = msg
            self._frames.notify_all()

    def _frame_after(self, count: int, deadline: float) -> tuple[Image | None, int]:
        """The latest image once more than ``count`` have arrived, or None at ``deadline``."""
        with self._frames:
            while self._count <= count:
                remaining = deadline - time.monotonic()
                if remaining <= 0 or rospy.is_shutdown():
                    return None, count
                self._frames.wait(min(remaining, _POLL))
            return self._latest, self._count

    def _bgr(self, msg: Image) -> np.ndarray:
        return convert.image_to_bgr(msg)

    def _on_get_mask(self, request: GetMaskRequest) -> GetMaskResponse:
        with self._request_lock:
            try:
                return self._answer(request)
            except (ValueError, TypeError) as error:
                rospy.logwarn("camera_node: %s", error)
                return GetMaskResponse(success=False, message=str(error))

    def _answer(self, request: GetMaskRequest) -> GetMaskResponse:
        timeout = float(self._config.timeout)
        deadline = time.monotonic() + timeout
        with self._frames:
            count = self._count
            static = None if request.new_static else self._static
        if static is None:
            static, count = self._frame_after(count, deadline)
            if static is None:
                return self._failure(f"no image on {self._topic} within {timeout:g} s of the "
                                     f"request to take the static frame")
            with self._frames:
                self._static = static
        dynamic, _ = self._frame_after(count, deadline)
        if dynamic is None:
            return self._failure(f"no new image on {self._topic} within {timeout:g} s of the "
                                 f"request")
        if self._binarizer_of is not static:
            try:
                self._binarizer = Binarizer(self._bgr(static), self._config.threshold,
                                            self._config.blur_kernel, self._config.blur_sigma)
            except (ValueError, TypeError) as error:
                with self._frames:  # the next image becomes the static frame
                    self._static = None
                raise ValueError(f"static frame unusable: {error}") from None
            self._binarizer_of = static
        frame = self._bgr(dynamic)
        height, width = self._binarizer.shape[:2]
        if frame.shape[:2] != (height, width):
            return self._failure(
                f"image on {self._topic} is {frame.shape[1]}x{frame.shape[0]} px but the "
                f"static frame is {width}x{height} px; request new_static to re-take it")
        mask = self._binarizer.mask(frame)
        mask_msg = convert.mask_to_image(mask, dynamic.header)
        self._mask_pub.publish(mask_msg)
        return GetMaskResponse(mask=mask_msg, success=True, message="")

    @staticmethod
    def _failure(message: str) -> GetMaskResponse:
        rospy.logwarn("camera_node: %s", message)
        return GetMaskResponse(success=False, message=message)


def main() -> None:
    rospy.init_node("camera_node")
    try:
        config = config_from_parameters()
    except (OSError, ValueError) as error:
        rospy.logfatal("camera_node: %s", error)
        raise SystemExit(1) from None
    CameraNode(config)
    rospy.loginfo("camera_node: serving %s from %s", rospy.resolve_name("~get_mask"),
                  IMAGE_TOPIC)
    rospy.spin()
