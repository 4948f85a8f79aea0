#include <gtest/gtest.h>

#include <thread>

#include "mcvio/core/bounded_queue.hpp"
#include "mcvio/core/error.hpp"
#include "mcvio/core/sensor.hpp"
#include "mcvio/core/time.hpp"

using namespace mcvio;

TEST(Time, Conversions) {
  EXPECT_EQ(fromSeconds(1.5), 1'500'000'000);
  EXPECT_EQ(fromSeconds(-0.25), -250'000'000);
  EXPECT_DOUBLE_EQ(toSeconds(2'500'000'000), 2.5);
  EXPECT_EQ(formatSeconds(1403715273262142976), "1403715273.262142976");
  EXPECT_EQ(formatSeconds(-5), "-0.000000005");
  // Unix-epoch nanoseconds survive the double round trip to within a microsecond.
  const Timestamp t = 1403715273262142976;
  EXPECT_LT(std::llabs(fromSeconds(toSeconds(t)) - t), 1000);
}

TEST(ErrorTest, CarriesWhere) {
  const Error e(atLine("imu0/data.csv", 17), "timestamp goes backwards");
  EXPECT_EQ(e.where(), "imu0/data.csv:17");
  EXPECT_STREQ(e.what(), "imu0/data.csv:17: timestamp goes backwards");
  EXPECT_EQ(atKey("cfg.yaml", "cameras[0].model", 4), "cfg.yaml: key 'cameras[0].model' (line 4)");
  EXPECT_EQ(atTime("cam1", 1'000'000'001), "cam1: t=1.000000001 s");
}

TEST(BoundedQueue, DeliversInOrderAcrossThreads) {
  BoundedQueue<int> q(4);
  constexpr int kN = 10000;
  std::thread producer([&] {
    for (int i = 0; i < kN; ++i) ASSERT_TRUE(q.push(i));
    q.close();
  });
  int expected = 0;
  while (auto v = q.pop()) {
    ASSERT_EQ(*v, expected);
    ++expected;
    ASSERT_LE(q.size(), q.capacity());
  }
  producer.join();
  EXPECT_EQ(expected, kN);
}

TEST(BoundedQueue, TryPushRefusesWhenFullAndCloseWakesWaiters) {
  BoundedQueue<int> q(2);
  EXPECT_TRUE(q.tryPush(1));
  EXPECT_TRUE(q.tryPush(2));
  EXPECT_FALSE(q.tryPush(3));
  std::thread blocked([&] { EXPECT_FALSE(q.push(4)); });  // blocks until close()
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  q.close();
  blocked.join();
  EXPECT_EQ(q.pop(), 1);  // what was queued is still drained after close
  EXPECT_EQ(q.pop(), 2);
  EXPECT_EQ(q.pop(), std::nullopt);
  EXPECT_THROW(BoundedQueue<int>(0), std::invalid_argument);
}

TEST(LazyImage, LoadsOnceAndReportsSource) {
  int loads = 0;
  LazyImage img("cam0/1.png", [&] {
    ++loads;
    return ImageU8(4, 3, 7);
  });
  EXPECT_EQ(loads, 0);
  EXPECT_EQ(img.get()->at(3, 2), 7);
  EXPECT_EQ(img.get()->width, 4);
  EXPECT_EQ(loads, 1);
  img.release();
  img.get();
  EXPECT_EQ(loads, 2);
  EXPECT_EQ(img.source(), "cam0/1.png");
  EXPECT_THROW(LazyImage().get(), Error);
}
