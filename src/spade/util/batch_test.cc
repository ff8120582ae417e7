#include "spade/util/batch.h"

#include <gtest/gtest.h>

#include <new>
#include <stdexcept>
#include <string>
#include <vector>

#include "spade/testing/testing.h"
#include "spade/util/check.h"

namespace spade {
namespace {

// Stands for c10::Error, cv::Exception and the like: derived from std::exception, not from spade::Error.
class ForeignError : public std::exception {
 public:
  const char* what() const noexcept override { return "foreign library failure"; }
};

TEST(RunBatchItem, EveryStdExceptionFailsOnlyItsItemAndIsNamed) {
  std::vector<std::string> reports;
  auto report = [&](const std::string& m) { reports.push_back(m); };
  int ran = 0;
  const std::vector<std::function<void()>> bodies = {
      [&] { ++ran; },
      [] { SPADE_THROW("bad image"); },
      [] { throw std::bad_alloc(); },
      [] { throw ForeignError(); },
      [] { throw std::out_of_range("index 7"); },
      [&] { ++ran; },
  };
  int failed = 0;
  for (size_t i = 0; i < bodies.size(); ++i) {
    if (!RunBatchItem("frame" + std::to_string(i), bodies[i], report)) ++failed;
  }
  EXPECT_EQ(ran, 2);  // the items after the failures still ran
  EXPECT_EQ(failed, 4);
  ASSERT_EQ(reports.size(), 4u);
  EXPECT_EQ(reports[0], "frame1: bad image");
  EXPECT_EQ(reports[1].rfind("frame2: ", 0), 0u) << reports[1];  // what() of bad_alloc is the library's
  EXPECT_EQ(reports[2], "frame3: foreign library failure");
  EXPECT_EQ(reports[3], "frame4: index 7");
}

TEST(RunBatchItem, OtherExceptionsPropagate) {
  EXPECT_THROW(RunBatchItem("x", [] { throw 42; }, [](const std::string&) {}), int);
}

}  // namespace
}  // namespace spade
