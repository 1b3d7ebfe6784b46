/// \file tokenizer.h
/// \brief CLIP's byte-level BPE tokenizer (the one open_clip and OpenAI CLIP ship as
/// `SimpleTokenizer`), reimplemented from its description: the merges file
/// `bpe_simple_vocab_16e6.txt.gz` (gzip or plain text; first line a version header, then one
/// "a b" merge per line, ranked by line), byte-to-unicode mapping of UTF-8 bytes, `</w>` on
/// the last symbol of each word, `<|startoftext|>` / `<|endoftext|>`, lower-casing and
/// whitespace cleaning, the regex pre-split, context length 77 padded with 0.
///
/// Ids: 0-255 the byte symbols, 256-511 the byte symbols with `</w>`, 512 + r the merge of
/// rank r, then start of text and end of text (49406 and 49407 with the real file, whose
/// first 48894 merges are used, as the reference does). So "a photo of a cat" gives
/// 49406 320 1125 539 320 2368 49407 with the real file.
///
/// \code
///   auto tokenizer = pugs::clip::ClipTokenizer::FromMergesFile("bpe_simple_vocab_16e6.txt.gz");
///   std::vector<std::int64_t> row = tokenizer.Tokenize("stainless steel");  // 77 ids
/// \endcode
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace pugs::clip {

inline constexpr int kClipContextLength = 77;
/// Merges the reference reads from its file (49152 - 256 - 2).
inline constexpr int kClipMaxMerges = 48894;

class ClipTokenizer {
 public:
  /// \brief Reads a merges file (gzip or plain); throws DataError naming the file if it
  /// cannot be read, has no merge, or has a line that is not two symbols. Blank lines are
  /// skipped; a repeated merge takes its last rank and id, as the reference's dicts do.
  static ClipTokenizer FromMergesFile(const std::filesystem::path& path);
  /// \brief From the merges file's text (after decompression); `origin` names it in errors.
  static ClipTokenizer FromMergesText(std::string_view text, const std::string& origin);

  /// \brief Text ids without start/end tokens, after cleaning and lower-casing.
  std::vector<int> Encode(std::string_view text) const;
  /// \brief One row of `context_length` ids: start, Encode(text), end, zero padding; too
  /// long a text is cut and its last id replaced by end of text (as open_clip does).
  std::vector<std::int64_t> Tokenize(std::string_view text, int context_length = kClipContextLength) const;
  /// \brief The BPE symbols (UTF-8, `</w>` kept) of one pre-split word, for diagnostics.
  std::vector<std::string> Bpe(std::string_view word) const;

  int start_of_text() const { return start_of_text_; }
  int end_of_text() const { return end_of_text_; }
  /// \brief Number of ids (rows of the token-embedding table the model must have).
  int vocab_size() const { return end_of_text_ + 1; }
  /// \brief Merge lines read (at most kClipMaxMerges).
  int merge_count() const { return end_of_text_ - 513; }

 private:
  std::unordered_map<std::string, int> encoder_;  // symbol -> id
  std::map<std::pair<std::string, std::string>, int> ranks_;
  int start_of_text_ = 0;
  int end_of_text_ = 0;
};

/// \brief The text as the tokenizer sees it: runs of whitespace to one space, trimmed,
/// lower-cased (ASCII exactly; other letters through the C.UTF-8 locale when available).
std::string CleanText(std::string_view text);

/// \brief The regex pre-split of CLIP's tokenizer on cleaned text: the two special tokens,
/// contractions ('s 't 're 've 'm 'll 'd), runs of letters, single digits, runs of other
/// non-space characters.
std::vector<std::string> PreSplit(std::string_view cleaned_text);

}  // namespace pugs::clip
