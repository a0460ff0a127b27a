// The Modbus map's publish and request paths allocate nothing: encoding a result, publishing it, reads,
// writes, a config commit with a word order switch (the image reordered) and refused requests with their
// reason strings, every malloc / operator new counted (support/alloc_counter.cpp). Its own binary.
#include <gtest/gtest.h>

#include <memory>

#include "alloc_counter.h"
#include "comms/modbus_map.h"

namespace seamhead::comms {
namespace {

TEST(ModbusNoAlloc, PublishReadWriteAllocateNothing) {
  auto server = std::make_unique<ModbusServer>(ServerConfig{});
  auto data = std::make_unique<ResultData>();
  auto image = std::make_unique<ResultImage>();
  data->scan_id = 9;
  data->path_point_count = 500;
  data->primitive_count = 3;
  std::array<std::uint16_t, kMaxReadQuantity> out{};
  std::uint16_t values[7] = {0, 17, 0, 0, 0, 0, 1};
  std::uint16_t bad[1] = {9};

  const std::size_t before = test::AllocationCount();
  EncodeResultImage(*data, WordOrder::kCDAB, image.get());
  for (int i = 0; i < 20; ++i) {
    data->scan_id = 10 + i;
    server->Publish(*data);
    Request q;
    q.function = 3, q.address = addr::kResultHeader, q.quantity = 64;
    EXPECT_TRUE(server->Handle(q, out).ok());
    q.function = 4, q.address = addr::kStatus, q.quantity = 32;
    EXPECT_TRUE(server->Handle(q, out).ok());
    Request rw;
    rw.function = 23, rw.address = addr::kPathPage, rw.quantity = kPageRegs, rw.write_address = addr::kPageIndex;
    const std::uint16_t page[] = {static_cast<std::uint16_t>(i)};
    rw.values = page;
    EXPECT_TRUE(server->Handle(rw, out).ok());
    // Config: word order flips every time (the published image is reordered), job 17, commit.
    values[0] = static_cast<std::uint16_t>(i % 2);
    std::uint16_t cfg[7];
    std::copy(values, values + 7, cfg);
    PutF32(cfg + 2, 520, static_cast<WordOrder>(i % 2));
    PutF32(cfg + 4, 700, static_cast<WordOrder>(i % 2));
    Request w;
    w.function = 16, w.address = addr::kConfig, w.quantity = 7, w.values = cfg;
    const Response r = server->Handle(w, out);
    EXPECT_TRUE(r.ok()) << r.reason;
    // Refused requests, reasons formatted.
    Request b;
    b.function = 6, b.address = addr::kCommandReg, b.quantity = 1, b.values = bad;
    EXPECT_EQ(server->Handle(b, out).exception, Exception::kIllegalDataValue);
    b.address = addr::kStatus;
    EXPECT_EQ(server->Handle(b, out).exception, Exception::kIllegalDataAddress);
    Request f;
    f.function = 5;
    EXPECT_EQ(server->Handle(f, out).exception, Exception::kIllegalFunction);
    HeadStatus st;
    st.heartbeat = static_cast<std::uint16_t>(i);
    server->SetStatus(st);
    Command c;
    (void)server->TakeCommand(&c);
  }
  EXPECT_EQ(test::AllocationCount(), before);
  auto probe = std::make_unique<int>(1);  // the counter does count
  EXPECT_GT(test::AllocationCount(), before);
}

}  // namespace
}  // namespace seamhead::comms
