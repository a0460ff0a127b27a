#include <gtest/gtest.h>

#include <span>
#include <string>

#include "algo/core/fixed_vector.h"
#include "algo/core/status.h"

namespace seamhead::test_status {
namespace {

Status Inner(int v) {
  if (v < 0) return Status::Error(Code::kOutOfRange, "value %d is negative", v);
  return Status::Ok();
}

Status Outer(int v, int* reached) {
  SH_TRY(Inner(v));
  *reached = 1;
  return Status::Ok();
}

Result<int> Twice(int v) {
  if (v > 100) return Status::Error(Code::kInvalidArgument, "too big: %d", v);
  return 2 * v;
}

Status UseTwice(int v, int* out) {
  SH_ASSIGN_OR_RETURN(int t, Twice(v));
  *out = t;
  return Status::Ok();
}

TEST(Status, OkAndErrorCarryCodeAndMessage) {
  EXPECT_TRUE(Status::Ok().ok());
  const Status s = Status::Error(Code::kDataLoss, "frame %d damaged", 7);
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.code(), Code::kDataLoss);
  EXPECT_STREQ(s.message(), "frame 7 damaged");
  EXPECT_STREQ(CodeName(s.code()), "data loss");
}

TEST(Status, TryPropagatesAndContextPrefixes) {
  int reached = 0;
  const Status s = Outer(-3, &reached);
  EXPECT_EQ(reached, 0);
  EXPECT_EQ(s.code(), Code::kOutOfRange);
  EXPECT_STREQ(s.WithContext("cfg.yaml: ").message(), "cfg.yaml: value -3 is negative");
  EXPECT_TRUE(Outer(2, &reached).ok());
  EXPECT_EQ(reached, 1);
}

TEST(Status, LongMessagesAreTruncatedNotOverflowed) {
  std::string big(1000, 'x');
  const Status s = Status::Error(Code::kInternal, "%s", big.c_str());
  EXPECT_EQ(std::strlen(s.message()), static_cast<std::size_t>(Status::kMaxMessage - 1));
}

TEST(Result, ValueOrStatus) {
  int out = 0;
  EXPECT_TRUE(UseTwice(21, &out).ok());
  EXPECT_EQ(out, 42);
  const Status s = UseTwice(500, &out);
  EXPECT_EQ(s.code(), Code::kInvalidArgument);
  EXPECT_STREQ(s.message(), "too big: 500");
}

TEST(ResultDeathTest, ValueOfAnErrorIsCheckedNotUndefined) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  const Result<int> r = Status::Error(Code::kNotFound, "calib.yaml: missing");
  EXPECT_DEATH((void)r.value(), "value of an error Result \\(not found\\): calib.yaml: missing");
  Result<std::string> s = Status::Error(Code::kDataLoss, "frame 3 damaged");
  EXPECT_DEATH((void)s->size(), "frame 3 damaged");
}

TEST(FixedVector, HoldsUpToItsCapacityAndRefusesMore) {
  FixedVector<int, 3> v;
  EXPECT_TRUE(v.empty());
  EXPECT_TRUE(v.push_back(1));
  EXPECT_TRUE(v.push_back(2));
  EXPECT_TRUE(v.push_back(3));
  EXPECT_TRUE(v.full());
  EXPECT_FALSE(v.push_back(4)) << "a full vector refuses, it does not grow";
  EXPECT_EQ(v.size(), 3);
  int sum = 0;
  for (int x : v) sum += x;
  EXPECT_EQ(sum, 6);
  v.clear();
  EXPECT_EQ(v.size(), 0);
  EXPECT_EQ(std::span<const int>(v).size(), 0u);
}

}  // namespace
}  // namespace seamhead::test_status
