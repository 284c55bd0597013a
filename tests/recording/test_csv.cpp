// recording::csv_field: RFC 4180 quoting of the CSV files the recording and the analysis write.
#include <gtest/gtest.h>

#include "recording/csv.hpp"

using tsmpc::recording::csv_field;

TEST(RecordingCsv, PlainFieldIsWrittenAsIs) {
  EXPECT_EQ(csv_field("plant"), "plant");
  EXPECT_EQ(csv_field(""), "");
  EXPECT_EQ(csv_field("a b;c\t'd'"), "a b;c\t'd'");
}

TEST(RecordingCsv, CommaIsQuoted) { EXPECT_EQ(csv_field("a,b"), "\"a,b\""); }

TEST(RecordingCsv, QuoteIsDoubledAndQuoted) {
  EXPECT_EQ(csv_field("say \"hi\""), "\"say \"\"hi\"\"\"");
  EXPECT_EQ(csv_field("\""), "\"\"\"\"");
}

TEST(RecordingCsv, LineBreaksAreQuoted) {
  EXPECT_EQ(csv_field("one\ntwo"), "\"one\ntwo\"");
  EXPECT_EQ(csv_field("one\r\ntwo"), "\"one\r\ntwo\"");
  EXPECT_EQ(csv_field("cr\r"), "\"cr\r\"");
}
