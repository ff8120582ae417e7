"""SKETCH, NOT RUN OR TESTED: a ROS 2 (rclpy) node publishing SPADE metric depth, using the `spade` module.

Debian 12 packages no ROS 2, so this file is not part of any build or test; it shows the shape of the integration
only (the tested ROS 1 node is src/spade/ros). It subscribes to a rectified colour image and a sparse depth image
(32FC1, metres, 0 = no point; e.g. stereo features or a DVL projected into the camera), estimates on a worker
thread (DepthEstimator.estimate releases the GIL, so the executor keeps spinning), and publishes depth and sigma
as 32FC1 images in metres (NaN = invalid, REP 118).

  PYTHONPATH=/path/to/build/src/spade/python ros2 run ... (or python3 ros2_depth_node_sketch.py)
  parameters: weights, backbone (files; empty: weight-free), device ("cpu" / "cuda")
"""

import threading

import numpy as np
import rclpy
from cv_bridge import CvBridge
from message_filters import ApproximateTimeSynchronizer, Subscriber
from rclpy.node import Node
from sensor_msgs.msg import Image

import spade


class SpadeDepthNode(Node):
    def __init__(self):
        super().__init__("spade_depth")
        weights = self.declare_parameter("weights", "").value
        backbone = self.declare_parameter("backbone", "").value
        device = self.declare_parameter("device", "cpu").value
        if weights or backbone:
            self.estimator = spade.DepthEstimator(weights=weights or None, backbone=backbone or None, device=device)
        else:
            self.estimator = spade.DepthEstimator(weight_free=True)
        self.get_logger().info(f"spade {spade.__version__}: {self.estimator.weights_summary}")
        self.bridge = CvBridge()
        self.depth_pub = self.create_publisher(Image, "depth", 1)
        self.sigma_pub = self.create_publisher(Image, "depth_sigma", 1)
        sync = ApproximateTimeSynchronizer([Subscriber(self, Image, "image_rect_color"),
                                            Subscriber(self, Image, "sparse_depth")], queue_size=5, slop=0.05)
        sync.registerCallback(self.on_frame)
        self.busy = threading.Lock()  # drop frames while one is being estimated (latest-frame policy)

    def on_frame(self, image_msg, sparse_msg):
        if not self.busy.acquire(blocking=False):
            return
        threading.Thread(target=self.estimate, args=(image_msg, sparse_msg), daemon=True).start()

    def estimate(self, image_msg, sparse_msg):
        try:
            rgb = np.ascontiguousarray(self.bridge.imgmsg_to_cv2(image_msg, desired_encoding="rgb8"))
            sparse = np.ascontiguousarray(self.bridge.imgmsg_to_cv2(sparse_msg, desired_encoding="32FC1"),
                                          dtype=np.float32)
            sparse = np.nan_to_num(sparse, nan=0.0, posinf=0.0, neginf=0.0)  # the module rejects NaN points
            result = self.estimator.estimate(rgb, sparse)  # sparse map: its own frame; output at the image size
            for pub, array in ((self.depth_pub, result.depth), (self.sigma_pub, result.confidence)):
                msg = self.bridge.cv2_to_imgmsg(array, encoding="32FC1")
                msg.header = image_msg.header
                pub.publish(msg)
        except (ValueError, RuntimeError) as e:  # spade.Error is a ValueError with the library's message
            self.get_logger().warn(f"frame skipped: {e}")
        finally:
            self.busy.release()


def main():
    rclpy.init()
    node = SpadeDepthNode()
    try:
        rclpy.spin(node)
    finally:
        node.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    main()
