// The fake CAN bus (unit tests only) behaves like the SocketCAN backend where tests look.
#include <gtest/gtest.h>

#include <cerrno>

#include "imptrack/hal/fake_can.hpp"

namespace hal = imptrack::hal;
using hal::CanConfig;
using hal::CanFrame;
using hal::Errc;
using hal::RxInfo;
using hal::fake::FakeCanBus;
using hal::fake::FakeCanPort;

namespace {

CanFrame make(std::uint32_t id, std::uint8_t len, std::uint8_t first = 0, bool ext = false) {
  CanFrame f;
  f.id = id;
  f.extended = ext;
  f.len = len;
  for (std::uint8_t i = 0; i < len; ++i) f.data[i] = static_cast<std::uint8_t>(first + i);
  return f;
}

// Generic code over the concept: what firmware/SIL code looks like (no virtual dispatch).
template <hal::CanPort Port>
int echo_all(Port& port, std::uint32_t add) {
  int n = 0;
  CanFrame f;
  RxInfo info;
  while (port.receive(f, info, 0).ok()) {
    f.id += add;
    EXPECT_TRUE(port.send(f).ok());
    ++n;
  }
  return n;
}

}  // namespace

TEST(FakeCan, DeliversToOtherPortsNotToSender) {
  FakeCanBus bus;
  FakeCanPort a, b, c;
  CanConfig cfg;
  ASSERT_TRUE(a.open(bus, cfg).ok());
  ASSERT_TRUE(b.open(bus, cfg).ok());
  ASSERT_TRUE(c.open(bus, cfg).ok());
  bus.set_time_ns(1234);
  ASSERT_TRUE(a.send(make(0x101, 8, 1)).ok());
  CanFrame f;
  RxInfo info;
  EXPECT_EQ(a.receive(f, info, 1000).code, Errc::kTimeout);
  for (FakeCanPort* p : {&b, &c}) {
    ASSERT_TRUE(p->receive(f, info, 0).ok());
    EXPECT_EQ(f, make(0x101, 8, 1));
    EXPECT_TRUE(info.has_timestamp);
    EXPECT_EQ(info.timestamp_ns, 1234);
    EXPECT_TRUE(info.has_drop_count);
    EXPECT_EQ(info.kernel_drops, 0u);
  }
  ASSERT_EQ(bus.log().size(), 1u);
  EXPECT_EQ(bus.log()[0].sender, a.id());
  EXPECT_EQ(a.stats().tx_frames, 1u);
  EXPECT_EQ(b.stats().rx_frames, 1u);
}

TEST(FakeCan, ReceiveOwn) {
  FakeCanBus bus;
  FakeCanPort a;
  CanConfig cfg;
  cfg.receive_own = true;
  ASSERT_TRUE(a.open(bus, cfg).ok());
  ASSERT_TRUE(a.send(make(0x7, 0)).ok());
  CanFrame f;
  RxInfo info;
  ASSERT_TRUE(a.receive(f, info, 0).ok());
  EXPECT_EQ(f.id, 0x7u);
  EXPECT_EQ(f.len, 0u);
}

TEST(FakeCan, FiltersHaveCanRawSemantics) {
  FakeCanBus bus;
  FakeCanPort tx, rx, inv;
  const hal::CanFilter only_0x10x[] = {{0x100, 0x7F0, false, true, false}};
  const hal::CanFilter not_0x101[] = {{0x101, 0x7FF, false, true, true}};
  CanConfig cfg;
  ASSERT_TRUE(tx.open(bus, cfg).ok());
  cfg.filters = only_0x10x;
  cfg.filter_count = 1;
  ASSERT_TRUE(rx.open(bus, cfg).ok());
  cfg.filters = not_0x101;
  ASSERT_TRUE(inv.open(bus, cfg).ok());
  for (std::uint32_t id : {0x100u, 0x101u, 0x10Fu, 0x180u}) ASSERT_TRUE(tx.send(make(id, 1)).ok());
  ASSERT_TRUE(tx.send(make(0x101, 1, 0, true)).ok());  // extended 0x101: flag differs
  EXPECT_EQ(rx.queued(), 3u);
  EXPECT_EQ(inv.queued(), 4u);  // all but standard 0x101
  CanFrame f;
  RxInfo info;
  std::uint32_t ids[3] = {};
  for (auto& id : ids) {
    ASSERT_TRUE(rx.receive(f, info, 0).ok());
    id = f.id;
  }
  EXPECT_EQ(ids[0], 0x100u);
  EXPECT_EQ(ids[1], 0x101u);
  EXPECT_EQ(ids[2], 0x10Fu);
}

TEST(FakeCan, FullQueueDropsAndCountsLikeRxqOvfl) {
  FakeCanBus bus("vcan0", 4);
  FakeCanPort tx, rx;
  CanConfig cfg;
  ASSERT_TRUE(tx.open(bus, cfg).ok());
  ASSERT_TRUE(rx.open(bus, cfg).ok());
  for (int i = 0; i < 10; ++i)
    ASSERT_TRUE(tx.send(make(0x200, 1, static_cast<std::uint8_t>(i))).ok());
  CanFrame f;
  RxInfo info;
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(rx.receive(f, info, 0).ok());
  EXPECT_EQ(info.kernel_drops, 0u);  // counter value when the frame was queued
  ASSERT_TRUE(tx.send(make(0x200, 1, 99)).ok());
  ASSERT_TRUE(rx.receive(f, info, 0).ok());
  EXPECT_EQ(f.data[0], 99);
  EXPECT_EQ(info.kernel_drops, 6u);
  EXPECT_EQ(rx.stats().rx_kernel_drops, 6u);
}

TEST(FakeCan, ErrorFramesReachPortsSelectingTheirClass) {
  FakeCanBus bus;
  FakeCanPort all, none, busoff_only;
  CanConfig cfg;
  ASSERT_TRUE(all.open(bus, cfg).ok());
  cfg.error_mask = 0;
  ASSERT_TRUE(none.open(bus, cfg).ok());
  cfg.error_mask = hal::can_err::kBusOff;
  ASSERT_TRUE(busoff_only.open(bus, cfg).ok());
  CanFrame e;
  e.error = true;
  e.id = hal::can_err::kController;
  e.len = 8;
  bus.inject(e);
  e.id = hal::can_err::kBusOff;
  bus.inject(e);
  EXPECT_EQ(all.queued(), 2u);
  EXPECT_EQ(none.queued(), 0u);
  EXPECT_EQ(busoff_only.queued(), 1u);
  CanFrame f;
  RxInfo info;
  ASSERT_TRUE(busoff_only.receive(f, info, 0).ok());
  EXPECT_TRUE(f.error);
  EXPECT_EQ(busoff_only.stats().rx_error_frames, 1u);
  EXPECT_EQ(busoff_only.stats().rx_frames, 0u);
}

TEST(FakeCan, SendRetriesAreBoundedAndCounted) {
  FakeCanBus bus;
  FakeCanPort tx, rx;
  CanConfig cfg;
  cfg.send_retries = 3;
  ASSERT_TRUE(tx.open(bus, cfg).ok());
  ASSERT_TRUE(rx.open(bus, cfg).ok());
  bus.fail_next_sends(2, ENOBUFS);  // recovers within the retry budget
  EXPECT_TRUE(tx.send(make(0x1, 1)).ok());
  EXPECT_EQ(tx.stats().tx_retries, 2u);
  EXPECT_EQ(rx.queued(), 1u);
  bus.fail_next_sends(100, EAGAIN);  // does not
  const hal::Status s = tx.send(make(0x1, 1));
  EXPECT_EQ(s.code, Errc::kBufferFull);
  EXPECT_EQ(s.sys_errno, EAGAIN);
  EXPECT_EQ(tx.stats().tx_retries, 5u);
  EXPECT_EQ(tx.stats().tx_failed, 1u);
  EXPECT_EQ(rx.queued(), 1u);
}

TEST(FakeCan, InvalidFramesAreRejected) {
  FakeCanBus bus;
  FakeCanPort tx;
  ASSERT_TRUE(tx.open(bus, CanConfig{}).ok());
  EXPECT_EQ(tx.send(make(0x800, 1)).code, Errc::kInvalidArgument);  // 12 bits, standard
  EXPECT_EQ(tx.send(make(0x20000000, 1, 0, true)).code, Errc::kInvalidArgument);
  CanFrame f = make(0x1, 8);
  f.len = 9;
  EXPECT_EQ(tx.send(f).code, Errc::kInvalidArgument);
  f.len = 1;
  f.error = true;
  EXPECT_EQ(tx.send(f).code, Errc::kInvalidArgument);
  EXPECT_TRUE(tx.send(make(0x1FFFFFFF, 8, 0, true)).ok());
  EXPECT_TRUE(bus.log().size() == 1);
}

TEST(FakeCan, OpenErrors) {
  FakeCanBus bus("vcan0");
  FakeCanPort p;
  CanConfig cfg;
  cfg.interface = "vcan9";
  EXPECT_EQ(p.open(bus, cfg).code, Errc::kNoSuchInterface);
  cfg.interface = "vcan0";
  cfg.filter_count = hal::kMaxFilters + 1;
  EXPECT_EQ(p.open(bus, cfg).code, Errc::kInvalidArgument);
  cfg.filter_count = 0;
  bus.set_up(false);
  EXPECT_EQ(p.open(bus, cfg).code, Errc::kInterfaceDown);
  CanFrame f;
  RxInfo info;
  EXPECT_EQ(p.send(make(1, 1)).code, Errc::kNotOpen);
  EXPECT_EQ(p.receive(f, info, 0).code, Errc::kNotOpen);
}

TEST(FakeCan, InterfaceDownAndUpWhileRunning) {
  FakeCanBus bus;
  FakeCanPort a, b;
  ASSERT_TRUE(a.open(bus, CanConfig{}).ok());
  ASSERT_TRUE(b.open(bus, CanConfig{}).ok());
  bus.set_up(false);
  EXPECT_EQ(a.send(make(1, 1)).code, Errc::kInterfaceDown);
  CanFrame f;
  RxInfo info;
  EXPECT_EQ(b.receive(f, info, 0).code, Errc::kInterfaceDown);  // once
  EXPECT_EQ(b.receive(f, info, 0).code, Errc::kTimeout);
  bus.set_up(true);
  EXPECT_TRUE(a.send(make(1, 1)).ok());
  EXPECT_TRUE(b.receive(f, info, 0).ok());
  EXPECT_EQ(b.stats().rx_interface_down, 1u);
}

TEST(FakeCan, GenericCodeOverTheConcept) {
  FakeCanBus bus;
  FakeCanPort node, tester;
  ASSERT_TRUE(node.open(bus, CanConfig{}).ok());
  ASSERT_TRUE(tester.open(bus, CanConfig{}).ok());
  ASSERT_TRUE(tester.send(make(0x100, 2)).ok());
  ASSERT_TRUE(tester.send(make(0x101, 2)).ok());
  EXPECT_EQ(echo_all(node, 0x80), 2);
  CanFrame f;
  RxInfo info;
  ASSERT_TRUE(tester.receive(f, info, 0).ok());
  EXPECT_EQ(f.id, 0x180u);
  ASSERT_TRUE(tester.receive(f, info, 0).ok());
  EXPECT_EQ(f.id, 0x181u);
}

TEST(FakeCan, PortOutlivingBusIsClosed) {
  FakeCanPort p;
  {
    FakeCanBus bus;
    ASSERT_TRUE(p.open(bus, CanConfig{}).ok());
  }
  EXPECT_FALSE(p.is_open());
  EXPECT_EQ(p.send(make(1, 1)).code, Errc::kNotOpen);
}
