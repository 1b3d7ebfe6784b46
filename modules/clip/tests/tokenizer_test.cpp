// CLIP's byte-level BPE: hand-derived sequences on the project's tiny vocabulary, and the
// published ids of real-vocabulary examples on a merges file with the real file's layout.
#include <gtest/gtest.h>
#include <zlib.h>

#include <filesystem>
#include <map>
#include <string>
#include <unistd.h>

#include "pugs/clip/tokenizer.h"
#include "pugs/core/error.h"

namespace pugs::clip {
namespace {

const std::filesystem::path kData = std::filesystem::path(PUGS_SOURCE_DIR) / "modules/clip/tests/data";

ClipTokenizer Tiny() { return ClipTokenizer::FromMergesFile(kData / "tiny_bpe_vocab.txt.gz"); }

// Ids of single byte symbols: printable bytes first ('!' = 0), then the others in byte order.
int ByteId(char c) { return static_cast<unsigned char>(c) - '!'; }
int ByteEowId(char c) { return 256 + ByteId(c); }

TEST(ClipTokenizer, TinyVocabularyLayout) {
  const ClipTokenizer t = Tiny();
  EXPECT_EQ(t.merge_count(), 28);
  EXPECT_EQ(t.start_of_text(), 540);  // 512 + 28
  EXPECT_EQ(t.end_of_text(), 541);
  EXPECT_EQ(t.vocab_size(), 542);
}

TEST(ClipTokenizer, TinyVocabularyHandDerivedWords) {
  const ClipTokenizer t = Tiny();
  // Merge ranks (line order): 0 "w o", 1 "o d</w>", 2 "wo od</w>", ... id = 512 + rank.
  EXPECT_EQ(t.Encode("wood"), (std::vector<int>{514}));
  EXPECT_EQ(t.Encode("metal"), (std::vector<int>{518}));
  EXPECT_EQ(t.Encode("steel"), (std::vector<int>{522}));
  EXPECT_EQ(t.Encode("glass"), (std::vector<int>{526}));
  EXPECT_EQ(t.Encode("ceramic"), (std::vector<int>{532}));
  EXPECT_EQ(t.Encode("oak"), (std::vector<int>{539}));
  // "plastic": "s t" (rank 7) outranks "a s" (12), so "plas" never forms: pl a st i c</w>.
  EXPECT_EQ(t.Bpe("plastic"), (std::vector<std::string>{"pl", "a", "st", "i", "c</w>"}));
  EXPECT_EQ(t.Encode("plastic"), (std::vector<int>{533, ByteId('a'), 519, ByteId('i'), ByteEowId('c')}));
  // "stainless": only "t a" (4) applies; the last symbol carries </w>.
  EXPECT_EQ(t.Encode("stainless"),
            (std::vector<int>{ByteId('s'), 516, ByteId('i'), ByteId('n'), ByteId('l'), ByteId('e'), ByteId('s'),
                              ByteEowId('s')}));
}

TEST(ClipTokenizer, CleaningCaseAndPreSplit) {
  const ClipTokenizer t = Tiny();
  EXPECT_EQ(CleanText("  Stainless \t\n STEEL!  "), "stainless steel!");
  EXPECT_EQ(PreSplit("stainless steel!"), (std::vector<std::string>{"stainless", "steel", "!"}));
  EXPECT_EQ(PreSplit("don't 42x"), (std::vector<std::string>{"don", "'t", "4", "2", "x"}));
  EXPECT_EQ(PreSplit("a,b.. c<|endoftext|>"), (std::vector<std::string>{"a", ",", "b", "..", "c", "<|endoftext|>"}));
  EXPECT_EQ(PreSplit("it's"), (std::vector<std::string>{"it", "'s"}));
  EXPECT_EQ(t.Encode("WOOD"), t.Encode("wood"));
  EXPECT_EQ(t.Encode("Stainless  STEEL!"), (std::vector<int>{ByteId('s'), 516, ByteId('i'), ByteId('n'), ByteId('l'),
                                                              ByteId('e'), ByteId('s'), ByteEowId('s'), 522, 256}));
  EXPECT_EQ(t.Encode("42"), (std::vector<int>{ByteEowId('4'), ByteEowId('2')}));
  EXPECT_EQ(t.Encode("don't"), (std::vector<int>{ByteId('d'), ByteId('o'), ByteEowId('n'), ByteId('\''), ByteEowId('t')}));
}

TEST(ClipTokenizer, NonAsciiBytes) {
  const ClipTokenizer t = Tiny();
  // "é" = C3 A9; both bytes are printable in CLIP's table: A9 is 94 + (0xA9 - 0xA1) = 102,
  // C3 is 106 + (0xC3 - 0xAE) = 127.
  EXPECT_EQ(t.Encode("\xC3\xA9"), (std::vector<int>{127, 256 + 102}));
  // A control byte maps past the 188 printable ones: byte 1 is index 189.
  EXPECT_EQ(t.Encode("\x01"), (std::vector<int>{256 + 189}));
  // An upper-case non-ASCII letter is lower-cased ("É" -> "é") when the C.UTF-8 locale exists.
  if (CleanText("\xC3\x89") == "\xC3\xA9") {
    EXPECT_EQ(t.Encode("\xC3\x89"), t.Encode("\xC3\xA9"));
  }
}

TEST(ClipTokenizer, ContextPaddingAndTruncation) {
  const ClipTokenizer t = Tiny();
  std::vector<std::int64_t> row = t.Tokenize("wood");
  ASSERT_EQ(row.size(), 77u);
  EXPECT_EQ(row[0], 540);
  EXPECT_EQ(row[1], 514);
  EXPECT_EQ(row[2], 541);
  for (std::size_t k = 3; k < row.size(); ++k) EXPECT_EQ(row[k], 0);
  EXPECT_EQ(t.Tokenize("")[1], 541);
  std::string long_text;
  for (int k = 0; k < 100; ++k) long_text += "wood ";
  row = t.Tokenize(long_text);
  ASSERT_EQ(row.size(), 77u);
  EXPECT_EQ(row.front(), 540);
  EXPECT_EQ(row[75], 514);
  EXPECT_EQ(row.back(), 541);  // cut, last id replaced by end of text
}

TEST(ClipTokenizer, BadVocabularies) {
  EXPECT_THROW(ClipTokenizer::FromMergesFile(kData / "missing.txt.gz"), DataError);
  EXPECT_THROW(ClipTokenizer::FromMergesText("#version only\n", "v"), DataError);
  try {
    ClipTokenizer::FromMergesText("#version\na b\nabc\n", "vocab.txt");
    FAIL();
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("vocab.txt: line 3"), std::string::npos) << e.what();
  }
}

// A merges file laid out like bpe_simple_vocab_16e6.txt.gz: a header, more than 48894 merges
// (only the first 48894 count), with the merges that build "photo", "of", "cat", "hello"
// and "world" at the ranks their real ids imply (id - 512) and filler everywhere else. The
// published ids of these examples then come out exactly, which checks the byte table, the
// `</w>` handling, the id layout, the header skip, the truncation and the special ids.
TEST(ClipTokenizer, PublishedIdsWithTheRealFileLayout) {
  std::map<int, std::string> at = {{27, "o f</w>"},        {600, "p h"},        {601, "t o</w>"},
                                   {602, "ph o"},           {613, "pho to</w>"}, {1800, "c a"},
                                   {1856, "ca t</w>"},      {400, "w o"},        {401, "r l"},
                                   {402, "rl d</w>"},       {490, "wo rld</w>"}, {2700, "h e"},
                                   {2701, "l l"},           {2702, "ll o</w>"},  {2794, "he llo</w>"}};
  std::string text = "\"bpe_simple_vocab_16e6.txt#version: 0.2\n";
  for (int rank = 0; rank < kClipMaxMerges; ++rank) {
    auto it = at.find(rank);
    text += (it != at.end() ? it->second : "qq" + std::to_string(rank) + " z") + "\n";
  }
  text += "h i</w>\n";  // past the limit: must be ignored
  const auto path = std::filesystem::temp_directory_path() / ("pugs_clip_vocab_" + std::to_string(::getpid()) + ".txt.gz");
  gzFile f = gzopen(path.c_str(), "wb");
  ASSERT_NE(f, nullptr);
  ASSERT_EQ(gzwrite(f, text.data(), static_cast<unsigned>(text.size())), static_cast<int>(text.size()));
  gzclose(f);
  const ClipTokenizer t = ClipTokenizer::FromMergesFile(path);
  std::filesystem::remove(path);
  EXPECT_EQ(t.vocab_size(), 49408);
  EXPECT_EQ(t.start_of_text(), 49406);
  EXPECT_EQ(t.end_of_text(), 49407);
  auto head = [&](const std::string& s, std::size_t n) {
    const auto row = t.Tokenize(s);
    return std::vector<std::int64_t>(row.begin(), row.begin() + static_cast<long>(n));
  };
  EXPECT_EQ(head("a photo of a cat", 7), (std::vector<std::int64_t>{49406, 320, 1125, 539, 320, 2368, 49407}));
  EXPECT_EQ(head("Hello, world!", 6), (std::vector<std::int64_t>{49406, 3306, 267, 1002, 256, 49407}));
  EXPECT_EQ(head("A PHOTO of  a Cat!", 8), (std::vector<std::int64_t>{49406, 320, 1125, 539, 320, 2368, 256, 49407}));
  EXPECT_EQ(t.Encode("hi"), (std::vector<int>{ByteId('h'), ByteEowId('i')}));  // merge 48895 not read
}

}  // namespace
}  // namespace pugs::clip
