#!/usr/bin/python3
"""Writes the ROS bags tests/io/test_rosbag.cpp reads, with ROS's own rosbag library, so that
mcvio's reader (src/io/rosbag.cpp, written from the format's description) is checked against
the reference writer rather than against itself.

    apt-get install python3-rosbag python3-sensor-msgs python3-roslz4   # Debian 12
    /usr/bin/python3 tests/data/rosbag/make_fixtures.py tests/data/rosbag

Every value is a formula of its index, repeated in the test:
  /cam0/image_raw  sensor_msgs/Image mono8, 24x16, pixel (x, y) of frame k = (3x + 5y + 7k) % 256
  /cam1/image_raw  sensor_msgs/Image bgr8, 24x16, rows padded to 80 bytes (step > 3 * width):
                   B = (11x + k) % 256, G = (13y + 2k) % 256, R = (17x + 19y) % 256
  /cam2/compressed sensor_msgs/CompressedImage, PNG of the cam0 pattern plus 1
  /cam3/image_raw  sensor_msgs/Image mono16 (little-endian), value = 256 * cam0's + 7
  /imu0            sensor_msgs/Imu at 200 Hz from T0 - 0.1 s to T0 + 0.4 s:
                   w = (0.01 i, -0.02, 0.03 + 1e-4 i), a = (0.1, 9.81, -0.2 + 1e-3 i)
  /chatter         std_msgs/String, to be ignored
with T0 = 1403715273.262142976 s, frame k stamped T0 + 50 ms k (k = 0..5), cam1 0.5 ms after
cam0. Messages are recorded 2 ms after their stamp. Bags: plain.bag (chunks of ~2 kB, so
several), bz2.bag, lz4.bag (the same messages compressed), imu_backwards.bag (only /imu0 and
/cam0/image_raw, IMU sample 5 stamped before sample 4).
"""
import struct
import sys
import zlib

import rosbag
import rospy
from sensor_msgs.msg import CompressedImage, Image, Imu
from std_msgs.msg import String

T0_SEC, T0_NSEC = 1403715273, 262142976
W, H, FRAMES = 24, 16, 6


def stamp(offset_ns):
    ns = T0_SEC * 10**9 + T0_NSEC + offset_ns
    return rospy.Time(ns // 10**9, ns % 10**9)


def png_gray8(width, height, rows):
    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)
    raw = b"".join(b"\x00" + bytes(r) for r in rows)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)) +
            chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def cam0(k):
    return [[(3 * x + 5 * y + 7 * k) % 256 for x in range(W)] for y in range(H)]


def messages(imu_backwards=False):
    out = []  # (record time, topic, message)
    for i in range(-20, 81):
        m = Imu()
        t_ns = i * 5_000_000
        if imu_backwards and i == 5:
            t_ns = 3 * 5_000_000 + 1
        m.header.seq = i + 20
        m.header.stamp = stamp(t_ns)
        m.header.frame_id = "imu4"
        m.orientation.w = 1.0
        m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = 0.01 * i, -0.02, 0.03 + 1e-4 * i
        m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = 0.1, 9.81, -0.2 + 1e-3 * i
        out.append((stamp(i * 5_000_000 + 2_000_000), "/imu0", m))
    for k in range(FRAMES):
        t_ns = k * 50_000_000
        img = Image(height=H, width=W, encoding="mono8", is_bigendian=0, step=W)
        img.header.seq, img.header.stamp, img.header.frame_id = k, stamp(t_ns), "cam0"
        img.data = bytes(v for row in cam0(k) for v in row)
        out.append((stamp(t_ns + 2_000_000), "/cam0/image_raw", img))

        step = 80
        c1 = Image(height=H, width=W, encoding="bgr8", is_bigendian=0, step=step)
        c1.header.seq, c1.header.stamp, c1.header.frame_id = k, stamp(t_ns + 500_000), "cam1"
        rows = []
        for y in range(H):
            row = []
            for x in range(W):
                row += [(11 * x + k) % 256, (13 * y + 2 * k) % 256, (17 * x + 19 * y) % 256]
            rows.append(bytes(row) + bytes(step - 3 * W))
        c1.data = b"".join(rows)
        out.append((stamp(t_ns + 2_500_000), "/cam1/image_raw", c1))

        c2 = CompressedImage(format="png")
        c2.header.seq, c2.header.stamp, c2.header.frame_id = k, stamp(t_ns), "cam2"
        c2.data = png_gray8(W, H, [[(v + 1) % 256 for v in row] for row in cam0(k)])
        out.append((stamp(t_ns + 2_000_000), "/cam2/compressed", c2))

        c3 = Image(height=H, width=W, encoding="mono16", is_bigendian=0, step=2 * W)
        c3.header.seq, c3.header.stamp, c3.header.frame_id = k, stamp(t_ns), "cam3"
        c3.data = b"".join(struct.pack("<H", 256 * v + 7) for row in cam0(k) for v in row)
        out.append((stamp(t_ns + 2_000_000), "/cam3/image_raw", c3))

        out.append((stamp(t_ns + 1_000_000), "/chatter", String(data="frame %d" % k)))
    out.sort(key=lambda m: m[0])
    return out


def write(path, compression, imu_backwards=False):
    with rosbag.Bag(path, "w", compression=compression, chunk_threshold=2048) as bag:
        for t, topic, msg in messages(imu_backwards):
            if not imu_backwards or topic in ("/imu0", "/cam0/image_raw"):
                bag.write(topic, msg, t)


if __name__ == "__main__":
    d = sys.argv[1] if len(sys.argv) > 1 else "."
    write(d + "/plain.bag", "none")
    write(d + "/bz2.bag", "bz2")
    write(d + "/lz4.bag", "lz4")
    write(d + "/imu_backwards.bag", "none", imu_backwards=True)
