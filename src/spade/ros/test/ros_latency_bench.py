#!/usr/bin/python3
# End-to-end timing of spade_ros through a real ROS master (not a CTest test): the Motorcycle pair published as
# stereo topics, depth received back.
#   latency:    one frame at a time (publish → depth received), median over --frames
#   throughput: --frames published back to back with the block policy (nothing dropped), frames/s out
# Usage: SPADE_ROS_NODE=build/src/spade/ros/spade_ros SPADE_ROS_REFERENCE=build/src/spade/ros/spade_ros_reference \
#        /usr/bin/python3 src/spade/ros/test/ros_latency_bench.py [--frames 15] [--hashinit KEYS.tsv]
import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import ros_node_test as t  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=15)
    ap.add_argument("--hashinit", default="", help="network path with hashinit weights (keys table)")
    ap.add_argument("--threads", type=int, default=0)
    a = ap.parse_args()
    t.setUpModule()
    import numpy as np
    from rospy import Time
    params = {"policy": "block", "queue_size": 4, "sync_queue_size": 50, "threads": a.threads}
    if a.hashinit:
        # start_node passes _weight_free:=true first; this later value wins
        params.update({"hashinit": a.hashinit, "weight_free": "false"})
    case = t.RosNodeTest("test_stereo_exact")
    try:
        proc, pubs, diag = case.stereo_setup("/bench", params, extra_topics=False)
        depth = case.collectors["depth"]
        warm = Time(1700001000, 0)
        case.publish_until(pubs, t.stereo_msgs(warm), warm, timeout=120)
        lat = []
        for i in range(a.frames):
            st = Time(1700002000 + i, 0)
            msgs = t.stereo_msgs(st)
            t0 = time.time()
            case.publish_all(pubs, msgs)
            m = depth.wait_for(lambda m, st=st: m.header.stamp == st, 120)
            assert m is not None
            lat.append((depth.arrival[st.to_nsec()] - t0) * 1e3)
        stamps = [Time(1700003000 + i, 0) for i in range(a.frames)]
        t0 = time.time()
        for st in stamps:
            case.publish_all(pubs, t.stereo_msgs(st))
        assert depth.wait_for(lambda m: m.header.stamp == stamps[-1], 600) is not None
        got = [s.to_nsec() for s in stamps if s.to_nsec() in depth.arrival]
        span = depth.arrival[stamps[-1].to_nsec()] - t0
        v = diag.wait(lambda v: int(v["completed"]) >= 2 * a.frames + 1)
        print("spade_ros %s: latency publish->depth median %.1f ms (p10 %.1f, p90 %.1f) over %d frames; "
              "throughput %.2f frames/s (%d of %d frames in %.2f s); node-reported pipeline latency %s ms"
              % ("hashinit networks" if a.hashinit else "weight-free", np.median(lat), np.percentile(lat, 10),
                 np.percentile(lat, 90), len(lat), len(got) / span, len(got), a.frames, span,
                 v.get("latency_ms") if v else "?"))
    finally:
        case.doCleanups()
        t.tearDownModule()
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    main()
