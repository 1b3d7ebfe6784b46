// CLIP byte-level BPE, from its published description (see tokenizer.h).
#include "pugs/clip/tokenizer.h"

#include <zlib.h>

#include <algorithm>
#include <climits>
#include <cwctype>
#include <locale>
#include <set>
#include <sstream>

#include "pugs/core/error.h"

namespace pugs::clip {
namespace {

constexpr const char* kStartOfText = "<|startoftext|>";
constexpr const char* kEndOfText = "<|endoftext|>";
constexpr const char* kEndOfWord = "</w>";

void AppendUtf8(std::string& out, char32_t cp) {
  if (cp < 0x80) {
    out += static_cast<char>(cp);
  } else if (cp < 0x800) {
    out += static_cast<char>(0xC0 | (cp >> 6));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  } else if (cp < 0x10000) {
    out += static_cast<char>(0xE0 | (cp >> 12));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  } else {
    out += static_cast<char>(0xF0 | (cp >> 18));
    out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
    out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (cp & 0x3F));
  }
}

// UTF-8 to code points; an invalid byte becomes U+FFFD (as Python's "replace" would).
std::u32string DecodeUtf8(std::string_view s) {
  std::u32string out;
  for (std::size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    int len = c < 0x80 ? 1 : (c >> 5) == 6 ? 2 : (c >> 4) == 14 ? 3 : (c >> 3) == 30 ? 4 : 0;
    if (len == 0 || i + len > s.size()) {
      out += U'\uFFFD';
      ++i;
      continue;
    }
    char32_t cp = len == 1 ? c : len == 2 ? (c & 0x1F) : len == 3 ? (c & 0x0F) : (c & 0x07);
    bool ok = true;
    for (int k = 1; k < len; ++k) {
      const auto d = static_cast<unsigned char>(s[i + k]);
      if ((d >> 6) != 2) ok = false;
      cp = (cp << 6) | (d & 0x3F);
    }
    if (!ok) {
      out += U'\uFFFD';
      ++i;
      continue;
    }
    out += cp;
    i += len;
  }
  return out;
}

std::string EncodeUtf8(std::u32string_view s) {
  std::string out;
  for (char32_t cp : s) AppendUtf8(out, cp);
  return out;
}

// Unicode classes for non-ASCII code points through the C.UTF-8 locale (glibc's tables);
// without it, every non-ASCII code point counts as a letter.
const std::ctype<wchar_t>* UnicodeCtype() {
  static const std::ctype<wchar_t>* facet = []() -> const std::ctype<wchar_t>* {
    try {
      static const std::locale utf8("C.UTF-8");
      return &std::use_facet<std::ctype<wchar_t>>(utf8);
    } catch (...) {
      return nullptr;
    }
  }();
  return facet;
}

bool IsSpace(char32_t c) {
  if (c < 0x80) return c == ' ' || (c >= 0x09 && c <= 0x0D) || (c >= 0x1C && c <= 0x1F);
  if (c == 0x85 || c == 0xA0) return true;
  const auto* f = UnicodeCtype();
  return f && f->is(std::ctype_base::space, static_cast<wchar_t>(c));
}
bool IsNumber(char32_t c) {
  if (c < 0x80) return c >= '0' && c <= '9';
  if (c == 0xB2 || c == 0xB3 || c == 0xB9 || (c >= 0xBC && c <= 0xBE)) return true;  // ² ³ ¹ ¼ ½ ¾
  const auto* f = UnicodeCtype();
  return f && f->is(std::ctype_base::digit, static_cast<wchar_t>(c));
}
bool IsLetter(char32_t c) {
  if (c < 0x80) return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z');
  if (IsSpace(c) || IsNumber(c)) return false;
  const auto* f = UnicodeCtype();
  if (!f) return true;
  return f->is(std::ctype_base::alpha, static_cast<wchar_t>(c));
}
char32_t ToLower(char32_t c) {
  if (c < 0x80) return (c >= 'A' && c <= 'Z') ? c + 32 : c;
  const auto* f = UnicodeCtype();
  return f ? static_cast<char32_t>(f->tolower(static_cast<wchar_t>(c))) : c;
}

// GPT-2/CLIP byte -> printable code point table; also gives each byte's vocabulary index.
struct ByteTable {
  char32_t to_unicode[256];
  int order[256];  // order[k] = byte at vocabulary index k
  ByteTable() {
    int k = 0;
    bool used[256] = {};
    auto take = [&](int lo, int hi) {
      for (int b = lo; b <= hi; ++b) {
        to_unicode[b] = static_cast<char32_t>(b);
        used[b] = true;
        order[k++] = b;
      }
    };
    take('!', '~');
    take(0xA1, 0xAC);
    take(0xAE, 0xFF);
    int n = 0;
    for (int b = 0; b < 256; ++b) {
      if (used[b]) continue;
      to_unicode[b] = static_cast<char32_t>(256 + n++);
      order[k++] = b;
    }
  }
};
const ByteTable& Bytes() {
  static const ByteTable table;
  return table;
}

std::string ReadMaybeGzip(const std::filesystem::path& path) {
  // gzread reads plain files unchanged, so the vocabulary may be given uncompressed too.
  gzFile file = gzopen(path.c_str(), "rb");
  if (!file) throw DataError(path.string(), "cannot open the BPE vocabulary");
  std::string text;
  char buffer[1 << 16];
  int n;
  while ((n = gzread(file, buffer, sizeof buffer)) > 0) text.append(buffer, static_cast<std::size_t>(n));
  int err = 0;
  const char* message = gzerror(file, &err);
  const std::string what = message ? message : "";
  gzclose(file);
  if (n < 0 || (err != Z_OK && err != Z_STREAM_END))
    throw DataError(path.string(), "cannot decompress the BPE vocabulary: " + what);
  return text;
}

}  // namespace

std::string CleanText(std::string_view text) {
  const std::u32string in = DecodeUtf8(text);
  std::u32string out;
  bool pending_space = false;
  for (char32_t c : in) {
    if (IsSpace(c)) {
      pending_space = !out.empty();
      continue;
    }
    if (pending_space) out += U' ';
    pending_space = false;
    out += ToLower(c);
  }
  return EncodeUtf8(out);
}

std::vector<std::string> PreSplit(std::string_view cleaned_text) {
  const std::u32string s = DecodeUtf8(cleaned_text);
  const std::u32string sot = U"<|startoftext|>", eot = U"<|endoftext|>";
  static const std::u32string kContractions[] = {U"s", U"t", U"re", U"ve", U"m", U"ll", U"d"};
  std::vector<std::string> out;
  std::size_t i = 0;
  auto starts_with = [&](std::size_t at, const std::u32string& w) {
    if (at + w.size() > s.size()) return false;
    for (std::size_t k = 0; k < w.size(); ++k)
      if (ToLower(s[at + k]) != w[k]) return false;
    return true;
  };
  while (i < s.size()) {
    const char32_t c = s[i];
    std::size_t j = i;
    if (starts_with(i, sot)) {
      j = i + sot.size();
    } else if (starts_with(i, eot)) {
      j = i + eot.size();
    } else if (c == U'\'' && [&] {
                 for (const auto& w : kContractions)
                   if (starts_with(i + 1, w)) {
                     j = i + 1 + w.size();
                     return true;
                   }
                 return false;
               }()) {
    } else if (IsLetter(c)) {
      while (j < s.size() && IsLetter(s[j])) ++j;
    } else if (IsNumber(c)) {
      j = i + 1;
    } else if (IsSpace(c)) {
      ++i;
      continue;
    } else {
      while (j < s.size() && !IsSpace(s[j]) && !IsLetter(s[j]) && !IsNumber(s[j])) ++j;
    }
    out.push_back(EncodeUtf8(s.substr(i, j - i)));
    i = j;
  }
  return out;
}

ClipTokenizer ClipTokenizer::FromMergesFile(const std::filesystem::path& path) {
  return FromMergesText(ReadMaybeGzip(path), path.string());
}

ClipTokenizer ClipTokenizer::FromMergesText(std::string_view text, const std::string& origin) {
  ClipTokenizer t;
  const ByteTable& bytes = Bytes();
  std::vector<std::string> vocab;
  vocab.reserve(512 + kClipMaxMerges + 2);
  for (int k = 0; k < 256; ++k) vocab.push_back(EncodeUtf8(std::u32string(1, bytes.to_unicode[bytes.order[k]])));
  for (int k = 0; k < 256; ++k) vocab.push_back(vocab[k] + kEndOfWord);

  std::size_t pos = text.find('\n');  // the first line is a version header
  if (pos == std::string_view::npos) throw DataError(origin, "BPE vocabulary has no merge lines");
  int line_number = 1;
  int merges = 0;
  while (pos < text.size() && merges < kClipMaxMerges) {
    const std::size_t end = std::min(text.find('\n', pos + 1), text.size());
    std::string_view line = text.substr(pos + 1, end - pos - 1);
    pos = end;
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.empty()) continue;
    const std::size_t space = line.find(' ');
    if (space == std::string_view::npos || space == 0 || space + 1 >= line.size() ||
        line.find(' ', space + 1) != std::string_view::npos)
      throw DataError(origin, "line " + std::to_string(line_number) + " is not a merge \"a b\": '" +
                                  std::string(line.substr(0, 60)) + "'");
    std::string a(line.substr(0, space)), b(line.substr(space + 1));
    // A repeated merge takes its last rank and id, as the reference's dicts do.
    t.ranks_[std::make_pair(a, b)] = merges++;
    vocab.push_back(a + b);
  }
  if (merges == 0) throw DataError(origin, "BPE vocabulary has no merge lines");
  vocab.push_back(kStartOfText);
  vocab.push_back(kEndOfText);
  for (std::size_t id = 0; id < vocab.size(); ++id) t.encoder_[vocab[id]] = static_cast<int>(id);
  t.start_of_text_ = static_cast<int>(vocab.size()) - 2;
  t.end_of_text_ = static_cast<int>(vocab.size()) - 1;
  return t;
}

std::vector<std::string> ClipTokenizer::Bpe(std::string_view token) const {
  if (token == kStartOfText || token == kEndOfText) return {std::string(token)};
  // Map the UTF-8 bytes to their printable symbols, one symbol per byte.
  const ByteTable& bytes = Bytes();
  std::vector<std::string> word;
  for (unsigned char b : token) word.push_back(EncodeUtf8(std::u32string(1, bytes.to_unicode[b])));
  if (word.empty()) return word;
  word.back() += kEndOfWord;
  while (word.size() > 1) {
    int best = INT_MAX;
    std::size_t best_at = 0;
    for (std::size_t k = 0; k + 1 < word.size(); ++k) {
      auto it = ranks_.find({word[k], word[k + 1]});
      if (it != ranks_.end() && it->second < best) {
        best = it->second;
        best_at = k;
      }
    }
    if (best == INT_MAX) break;
    const std::string first = word[best_at], second = word[best_at + 1];
    std::vector<std::string> merged;
    for (std::size_t k = 0; k < word.size();) {
      if (k + 1 < word.size() && word[k] == first && word[k + 1] == second) {
        merged.push_back(first + second);
        k += 2;
      } else {
        merged.push_back(word[k]);
        ++k;
      }
    }
    word = std::move(merged);
  }
  return word;
}

std::vector<int> ClipTokenizer::Encode(std::string_view text) const {
  std::vector<int> ids;
  for (const std::string& token : PreSplit(CleanText(text))) {
    for (const std::string& symbol : Bpe(token)) {
      auto it = encoder_.find(symbol);
      // Every byte symbol and every merge result is in the vocabulary, so this cannot miss.
      if (it == encoder_.end()) throw std::logic_error("BPE symbol not in vocabulary: " + symbol);
      ids.push_back(it->second);
    }
  }
  return ids;
}

std::vector<std::int64_t> ClipTokenizer::Tokenize(std::string_view text, int context_length) const {
  std::vector<std::int64_t> row(static_cast<std::size_t>(context_length), 0);
  std::vector<int> ids = Encode(text);
  ids.insert(ids.begin(), start_of_text_);
  ids.push_back(end_of_text_);
  if (static_cast<int>(ids.size()) > context_length) {
    ids.resize(static_cast<std::size_t>(context_length));
    ids.back() = end_of_text_;
  }
  std::copy(ids.begin(), ids.end(), row.begin());
  return row;
}

}  // namespace pugs::clip
