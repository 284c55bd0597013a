// LoopBatcher and LoopBatchGaps (dds/loop_batch.hpp) against counts kept by hand: every sample
// added comes out once, in order, in batches within the IDL's bounds that serialise within the
// type's maximum size; the counts before each batch are the samples of the earlier ones; a
// receiver counts exactly the samples of the batches it did not get, and nothing before the
// first batch of a run it joins late.
#include <gtest/gtest.h>

#include <algorithm>

#include <fastdds/rtps/common/SerializedPayload.h>

#include <tsmpc/dds/loop_batch.hpp>
#include <tsmpc/dds/qos.hpp>

namespace {

namespace tdds = tsmpc::dds;
namespace msg = tsmpc::msg;
namespace fdds = eprosima::fastdds::dds;
using BT = tdds::BatchTopic;
using namespace std::chrono_literals;

msg::PlantState state(uint32_t k) {
  msg::PlantState s;
  s.run_id("run-a");
  s.step(k);
  s.t(0.1 * k);
  s.x({1.0 * k, 0, 0, 0, 0, 0});
  return s;
}
msg::LocalControl local(uint32_t k, uint8_t region) {
  msg::LocalControl l;
  l.run_id("run-a");
  l.step(k);
  l.region(region);
  return l;
}
msg::Command command(uint32_t k) {
  msg::Command c;
  c.run_id("run-a");
  c.step(k);
  return c;
}

// Steps 0..n-1 of a run: a state, four local controls and a command each.
tdds::LoopBatcher steps(uint32_t n) {
  tdds::LoopBatcher b;
  b.begin("run-a");
  for (uint32_t k = 0; k < n; ++k) {
    b.add(state(k), tdds::sample_times(1000 + k, 900 + k));
    for (uint8_t r = 1; r <= 4; ++r) b.add(local(k, r), tdds::sample_times(2000 + k, 0));
    b.add(command(k), tdds::sample_times(3000 + k, 0));
  }
  return b;
}

// How many batches steps(n) makes: a batch closes when one of its arrays is full, so the topic
// that fills its array first decides (the 4 local controls a step, here).
size_t batches_of(uint32_t n) {
  const auto full = [](size_t samples, size_t cap) { return (samples + cap - 1) / cap; };
  return std::max({full(n, tdds::kBatchCapacity[0]), full(4 * n, tdds::kBatchCapacity[2]),
                   full(n, tdds::kBatchCapacity[3])});
}

TEST(LoopBatch, EverySampleOnceInOrderWithinTheBoundsAndCounted) {
  auto batcher = steps(100);  // 400 local controls: 8 batches by the 56-local-control bound
  const auto batches = batcher.take();
  ASSERT_EQ(batches.size(), batches_of(100));
  ASSERT_EQ(batches.size(), 8u);
  uint32_t next_state = 0, next_command = 0;
  size_t locals = 0;
  tdds::BatchCounts before{};
  for (size_t i = 0; i < batches.size(); ++i) {
    const auto& b = batches[i];
    EXPECT_EQ(b.seq(), i);
    EXPECT_EQ(b.run_id().to_string(), "run-a");
    EXPECT_EQ(b.before(), before) << "batch " << i;
    EXPECT_LE(b.states().size(), tdds::kBatchCapacity[0]);
    EXPECT_LE(b.local_controls().size(), tdds::kBatchCapacity[2]);
    EXPECT_LE(b.commands().size(), tdds::kBatchCapacity[3]);
    EXPECT_FALSE(b.last());
    for (const auto& s : b.states()) {
      EXPECT_EQ(s.sample().step(), next_state);
      EXPECT_EQ(s.times().recv_ns(), 1000 + next_state);
      EXPECT_EQ(s.times().src_ns(), 900 + next_state);
      ++next_state;
    }
    for (const auto& c : b.commands()) EXPECT_EQ(c.sample().step(), next_command++);
    locals += b.local_controls().size();
    before[0] += b.states().size();
    before[1] += b.memberships().size();
    before[2] += b.local_controls().size();
    before[3] += b.commands().size();
  }
  EXPECT_EQ(next_state, 100u);
  EXPECT_EQ(next_command, 100u);
  EXPECT_EQ(locals, 400u);
  EXPECT_TRUE(batcher.empty());
  EXPECT_TRUE(batcher.take().empty()) << "nothing added since: no batch";
}

TEST(LoopBatch, LastMarksTheFinalBatchAndIsWrittenEvenEmpty) {
  auto batcher = steps(3);
  auto out = batcher.take(/*last=*/true);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].last());
  EXPECT_EQ(out[0].states().size(), 3u);
  tdds::LoopBatcher idle;
  idle.begin("run-b");
  out = idle.take(true);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].last());
  EXPECT_TRUE(out[0].states().empty());
}

TEST(LoopBatch, FullBatchSerialisesWithinTheTypeMaximum) {
  // Every array at its bound, every string at its longest.
  const std::string run(64, 'r');
  msg::LoopBatch full;
  full.run_id(run);
  msg::StampedPlantState ss;
  auto s = state(1);
  s.run_id(run);
  ss.sample(s);
  msg::StampedMembership sm;
  msg::Membership m;
  m.run_id(run);
  sm.sample(m);
  msg::StampedLocalControl sl;
  auto l = local(1, 1);
  l.run_id(run);
  l.controller_id(std::string(64, 'c'));
  sl.sample(l);
  msg::StampedCommand sc;
  auto c = command(1);
  c.run_id(run);
  sc.sample(c);
  full.states().assign(tdds::kBatchCapacity[0], ss);
  full.memberships().assign(tdds::kBatchCapacity[1], sm);
  full.local_controls().assign(tdds::kBatchCapacity[2], sl);
  full.commands().assign(tdds::kBatchCapacity[3], sc);
  msg::LoopBatchPubSubType type;
  eprosima::fastrtps::rtps::SerializedPayload_t payload(type.m_typeSize);
  ASSERT_TRUE(type.serialize(&full, &payload));
  EXPECT_LE(payload.length, type.m_typeSize);
  EXPECT_LT(type.m_typeSize, 64u * 1024u) << "one UDP datagram, no fragmentation";
  msg::LoopBatch back;
  ASSERT_TRUE(type.deserialize(&payload, &back));
  EXPECT_EQ(back, full);
  // One more state than the bound is what the batcher never writes: it closes a batch when an
  // array is full.
  tdds::LoopBatcher batcher;
  batcher.begin(run);
  for (size_t k = 0; k <= tdds::kBatchCapacity[0]; ++k) batcher.add(s, tdds::sample_times(1, 1));
  const auto out = batcher.take();
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].states().size(), tdds::kBatchCapacity[0]);
  EXPECT_EQ(out[1].states().size(), 1u);
}

TEST(LoopBatch, ReceiverCountsExactlyTheSamplesOfLostBatches) {
  auto batcher = steps(100);
  batcher.set_foreign({0, 0, 0, 7});
  const auto batches = batcher.take();
  ASSERT_EQ(batches.size(), batches_of(100));
  tdds::LoopBatchGaps gaps;
  gaps.accept(batches[0]);
  gaps.accept(batches[2]);  // batch 1 lost
  gaps.accept(batches[3]);
  EXPECT_EQ(gaps.lost(BT::plant_state), batches[1].states().size());
  EXPECT_EQ(gaps.lost(BT::local_control), batches[1].local_controls().size());
  EXPECT_EQ(gaps.lost(BT::command), batches[1].commands().size());
  EXPECT_EQ(gaps.lost(BT::membership), 0u);
  EXPECT_EQ(gaps.foreign(BT::command), 7u);
  EXPECT_EQ(gaps.batches(), 3u);
}

TEST(LoopBatch, ReceiverJoiningLateCountsNothingBeforeItsFirstBatchAndAGreetingIsNoGap) {
  auto batcher = steps(100);
  const auto batches = batcher.take();
  tdds::LoopBatchGaps late;
  late.accept(batches[2]);
  late.accept(batches[3]);
  EXPECT_EQ(late.lost(BT::plant_state), 0u);
  EXPECT_EQ(late.lost(BT::command), 0u);

  tdds::LoopBatcher b;
  b.begin("run-a");
  tdds::LoopBatchGaps g;
  g.accept(b.greeting());
  b.add(state(0), tdds::sample_times(1, 1));
  for (const auto& x : b.take()) g.accept(x);
  g.accept(b.greeting());
  b.add(state(1), tdds::sample_times(1, 1));
  for (const auto& x : b.take()) g.accept(x);
  EXPECT_EQ(g.lost(BT::plant_state), 0u);
  EXPECT_EQ(g.batches(), 4u);

  // A new run starts the counts again, with no loss.
  b.begin("run-b");
  b.add(state(0), tdds::sample_times(1, 1));
  for (const auto& x : b.take()) g.accept(x);
  EXPECT_EQ(g.lost(BT::plant_state), 0u);
}

// The writer's greeting over real DDS (domain 82, test_dds.cpp's fixed domains): written when a
// reader matches, repeated every kGreetingRepeat and not sooner, until a batch with samples went
// out; the batches' sequence numbers say exactly which greetings were written.
TEST(LoopBatch, WriterRepeatsItsGreetingUntilABatchWithSamplesWentOut) {
  auto recorder = tdds::Participant::create(82, "tsmpc-recorder");
  auto bridge = tdds::Participant::create(82, "tsmpc-bridge");
  tdds::LoopBatchWriter w(recorder);
  using C = tdds::LoopBatchWriter::Clock;
  const auto t0 = C::now();
  EXPECT_FALSE(w.greet(t0)) << "no reader yet";
  EXPECT_FALSE(w.greeting_due());
  const auto q = tdds::qos::loop_batch_reader();
  EXPECT_EQ(q.reliability().kind, fdds::BEST_EFFORT_RELIABILITY_QOS);
  tdds::Reader<msg::LoopBatch> r(bridge, q);
  {
    tdds::Waiter m;
    m.attach(w.matched_condition());
    m.attach(r.condition(fdds::StatusMask::subscription_matched()));
    while (w.matched() < 1 || r.matched() < 1) ASSERT_FALSE(m.wait(10s).empty()) << "the reader never matched";
  }
  tdds::Waiter data;
  data.attach(r.condition(fdds::StatusMask::data_available()));
  const auto next = [&] {
    msg::LoopBatch b;
    while (!r.take(b)) EXPECT_FALSE(data.wait(10s).empty()) << "no batch came";
    return b;
  };
  w.batcher().begin("run-a");
  EXPECT_TRUE(w.greet(t0));  // seq 0
  ASSERT_TRUE(w.greeting_due());
  EXPECT_EQ(*w.greeting_due(), t0 + tdds::LoopBatchWriter::kGreetingRepeat);
  EXPECT_TRUE(w.greet(t0 + 50ms));   // not due: nothing written
  EXPECT_TRUE(w.greet(t0 + 100ms));  // seq 1
  EXPECT_EQ(*w.greeting_due(), t0 + 200ms);
  EXPECT_EQ(w.send(), 0u);           // nothing batched: nothing written, the repetition goes on
  ASSERT_TRUE(w.greeting_due());
  w.batcher().add(state(0), tdds::sample_times(1, 1));
  EXPECT_EQ(w.send(), 0u);           // seq 2, with a sample
  EXPECT_FALSE(w.greeting_due()) << "a batch with samples ends the repetition";
  EXPECT_TRUE(w.greet(t0 + 10s));    // nothing written
  w.batcher().add(state(1), tdds::sample_times(2, 2));
  EXPECT_EQ(w.send(/*last=*/true), 0u);  // seq 3

  std::vector<uint64_t> seqs;
  std::vector<size_t> states;
  for (;;) {
    const auto b = next();
    seqs.push_back(b.seq());
    states.push_back(b.states().size());
    if (b.last()) break;
  }
  EXPECT_EQ(seqs, (std::vector<uint64_t>{0, 1, 2, 3}));
  EXPECT_EQ(states, (std::vector<size_t>{0, 0, 1, 1}));
}

}  // namespace
