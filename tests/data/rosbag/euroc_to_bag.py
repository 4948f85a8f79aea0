#!/usr/bin/python3
"""Writes an EuRoC / ASL dataset folder as a ROS bag with ROS's own rosbag library, the way
EuRoC's bags are laid out (/camK/image_raw sensor_msgs/Image mono8, /imu0 sensor_msgs/Imu,
each recorded at its stamp), to check by hand that `mcvio run` gives the same trajectory on
both (docs/datasets.md):

    apt-get install python3-rosbag python3-sensor-msgs python3-roslz4 python3-pil   # Debian 12
    /usr/bin/python3 tests/data/rosbag/euroc_to_bag.py DATASET OUT.bag [none|bz2|lz4] [--compressed]

--compressed stores each image's PNG file as a sensor_msgs/CompressedImage on
/camK/image_raw/compressed instead.
"""
import csv
import os
import sys

import rosbag
import rospy
from PIL import Image as PilImage
from sensor_msgs.msg import CompressedImage, Image, Imu


def stamp(ns):
    return rospy.Time(ns // 10**9, ns % 10**9)


def rows(path):
    with open(path) as f:
        return [r for r in csv.reader(f) if r and not r[0].startswith("#")]


def main(src, out, compression="none", compressed=False):
    mav0 = os.path.join(src, "mav0")
    msgs = []
    for r in rows(os.path.join(mav0, "imu0", "data.csv")):
        t = int(r[0])
        m = Imu()
        m.header.stamp, m.header.frame_id = stamp(t), "imu0"
        m.orientation_covariance[0] = -1  # no orientation, as the REP says
        m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = map(float, r[1:4])
        m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = map(float, r[4:7])
        msgs.append((t, "/imu0", m))
    cams = sorted(d for d in os.listdir(mav0) if d.startswith("cam") and os.path.isdir(os.path.join(mav0, d)))
    for cam in cams:
        for seq, r in enumerate(rows(os.path.join(mav0, cam, "data.csv"))):
            t, name = int(r[0]), r[1].strip()
            path = os.path.join(mav0, cam, "data", name)
            if not os.path.exists(path):  # listed but absent (V1_01 has four): not recorded
                print("skipped, not found: " + path, file=sys.stderr)
                continue
            if compressed:
                m = CompressedImage(format="png")
                with open(path, "rb") as f:
                    m.data = f.read()
                topic = "/%s/image_raw/compressed" % cam
            else:
                im = PilImage.open(path).convert("L")
                m = Image(height=im.height, width=im.width, encoding="mono8", is_bigendian=0, step=im.width)
                m.data = im.tobytes()
                topic = "/%s/image_raw" % cam
            m.header.seq, m.header.stamp, m.header.frame_id = seq, stamp(t), cam
            msgs.append((t, topic, m))
    msgs.sort(key=lambda m: m[0])
    with rosbag.Bag(out, "w", compression=compression) as bag:
        for t, topic, m in msgs:
            bag.write(topic, m, stamp(t))


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--compressed"]
    main(args[0], args[1], args[2] if len(args) > 2 else "none", "--compressed" in sys.argv)
