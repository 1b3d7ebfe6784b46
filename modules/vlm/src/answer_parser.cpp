#include "pugs/vlm/answer_parser.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <set>
#include <sstream>

namespace pugs::vlm {
namespace {

using json = nlohmann::ordered_json;  // keeps the order the model listed materials in

// ---------------------------------------------------------------------------------------
// Text helpers

std::string Lower(std::string_view text) {
  std::string out(text);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::string Trim(std::string_view text) {
  std::size_t begin = 0, end = text.size();
  while (begin < end && std::isspace(static_cast<unsigned char>(text[begin]))) ++begin;
  while (end > begin && std::isspace(static_cast<unsigned char>(text[end - 1]))) --end;
  return std::string(text.substr(begin, end - begin));
}

// Messages are one line and short, whatever the model wrote.
std::string Excerpt(std::string_view text, std::size_t max_chars = 40) {
  std::string out;
  for (char c : text.substr(0, std::min(text.size(), max_chars))) {
    out.push_back(c == '\n' || c == '\r' || c == '\t' ? ' ' : c);
  }
  if (text.size() > max_chars) out += "...";
  return "'" + out + "'";
}

std::string FormatNumber(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

void ReplaceAll(std::string& text, std::string_view from, std::string_view to) {
  std::size_t pos = 0;
  while ((pos = text.find(from, pos)) != std::string::npos) {
    text.replace(pos, from.size(), to);
    pos += to.size();
  }
}

// Maps the Unicode characters models like to use (dashes, minus, superscripts, times,
// approximately, special spaces) onto ASCII so the scanner below sees one alphabet.
std::string NormaliseQuantityText(std::string_view text) {
  std::string s(text);
  static const std::pair<const char*, const char*> kReplacements[] = {
      {"\xE2\x80\x90", "-"},  {"\xE2\x80\x91", "-"},  {"\xE2\x80\x92", "-"},
      {"\xE2\x80\x93", "-"},  {"\xE2\x80\x94", "-"},  {"\xE2\x88\x92", "-"},
      {"\xC3\x97", "x"},      {"\xE2\x81\xBB", "^-"}, {"\xC2\xB3", "^3"},
      {"\xC2\xB2", "^2"},     {"\xE2\x89\x88", " "},  {"\xC2\xB7", " "},
      {"\xC2\xA0", " "},      {"\xE2\x80\x89", " "},  {"\xE2\x80\xAF", " "},
      {"\xE2\x80\x8A", " "},  {"~", " "},             {"\xE2\x88\xBC", " "},
  };
  for (const auto& [from, to] : kReplacements) ReplaceAll(s, from, to);
  ReplaceAll(s, "^-^", "^-");  // "m⁻³" became "m^-^3"
  return Lower(s);
}

bool IsDigit(char c) { return std::isdigit(static_cast<unsigned char>(c)) != 0; }
bool IsAlpha(char c) { return std::isalpha(static_cast<unsigned char>(c)) != 0; }

// ---------------------------------------------------------------------------------------
// Units

struct UnitRule {
  const char* pattern;
  double scale;
  double offset;
  bool exact;  // whole unit text must equal the pattern (single letters)
};

const std::vector<UnitRule>& UnitRules(Quantity quantity) {
  static const std::vector<UnitRule> kDensity = {
      {"kg/m", 1, 0, false},        {"percubicmet", 1, 0, false}, {"kgm^-3", 1, 0, false},
      {"percubiccent", 1000, 0, false},
      {"kg/dm", 1000, 0, false},    {"kg/l", 1000, 0, false},    {"g/cm", 1000, 0, false},
      {"g/cc", 1000, 0, false}, {"g/ml", 1000, 0, false},
      {"gcm^-3", 1000, 0, false},   {"g/l", 1, 0, false},        {"t/m", 1000, 0, false},
      {"lb/ft", 16.018463, 0, false}, {"lb/in", 27679.9047, 0, false}};
  static const std::vector<UnitRule> kModulus = {
      {"gpa", 1, 0, false},     {"tpa", 1000, 0, false},   {"mpa", 1e-3, 0, false},
      {"n/mm", 1e-3, 0, false}, {"kpa", 1e-6, 0, false},   {"ksi", 6.894757e-3, 0, false},
      {"psi", 6.894757e-6, 0, false}, {"pa", 1e-9, 0, false}};
  static const std::vector<UnitRule> kHardness = {
      {"shored", 1, 100, false}, {"shd", 1, 100, false},   {"durometerd", 1, 100, false},
      {"shorea", 1, 0, false},   {"sha", 1, 0, false},     {"durometera", 1, 0, false},
      {"shore", 1, 0, false},    {"d", 1, 100, true},      {"hd", 1, 100, true},
      {"a", 1, 0, true},         {"ha", 1, 0, true}};
  static const std::vector<UnitRule> kFriction = {};
  static const std::vector<UnitRule> kVolume = {
      {"mm^3", 1e-9, 0, false},  {"mm3", 1e-9, 0, false},  {"cubicmillim", 1e-9, 0, false},
      {"cm^3", 1e-6, 0, false},  {"cm3", 1e-6, 0, false},  {"cubiccentim", 1e-6, 0, false},
      {"dm^3", 1e-3, 0, false},  {"dm3", 1e-3, 0, false},  {"ft^3", 0.0283168, 0, false},
      {"cubicf", 0.0283168, 0, false}, {"in^3", 1.6387064e-5, 0, false},
      {"m^3", 1, 0, false},      {"m3", 1, 0, false},      {"cubicmet", 1, 0, false},
      {"ml", 1e-6, 0, false},    {"millilit", 1e-6, 0, false}, {"cc", 1e-6, 0, false},
      {"lit", 1e-3, 0, false},   {"l", 1e-3, 0, true}};
  // Lengths (thickness). Patterns are matched in order: "mm" and "cm" before a bare "m".
  static const std::vector<UnitRule> kLength = {
      {"millim", 1e-3, 0, false}, {"centim", 1e-2, 0, false}, {"microm", 1e-6, 0, false},
      {"mm", 1e-3, 0, false},     {"cm", 1e-2, 0, false},     {"um", 1e-6, 0, true},
      {"inch", 0.0254, 0, false}, {"in", 0.0254, 0, true},    {"met", 1, 0, false},
      {"m", 1, 0, true}};
  switch (quantity) {
    case Quantity::kDensity: return kDensity;
    case Quantity::kYoungsModulus: return kModulus;
    case Quantity::kHardness: return kHardness;
    case Quantity::kFriction: return kFriction;
    case Quantity::kPureVolume: return kVolume;
    case Quantity::kThickness: return kLength;
  }
  return kFriction;
}

// The unit the prompts ask each quantity in: a value without a recognised unit is read in it.
const char* PromptUnit(Quantity quantity) {
  switch (quantity) {
    case Quantity::kDensity:
      return "kg/m^3";
    case Quantity::kYoungsModulus:
      return "GPa";
    case Quantity::kHardness:
      return "Shore A (0-100)";
    case Quantity::kFriction:
      return "a friction coefficient";
    case Quantity::kPureVolume:
      return "m^3";
    case Quantity::kThickness:
      return "centimetres";
  }
  return "";
}

const UnitRule* MatchUnit(const std::string& unit_text, Quantity quantity) {
  for (const UnitRule& rule : UnitRules(quantity)) {
    if (rule.exact ? unit_text == rule.pattern : unit_text.find(rule.pattern) != std::string::npos)
      return &rule;
  }
  return nullptr;
}

// A unit of another quantity ("GPa" given for a density) means the value is not what we
// asked for; single-letter units are too ambiguous to count.
const char* ForeignUnit(const std::string& unit_text, Quantity quantity) {
  for (Quantity other : {Quantity::kDensity, Quantity::kYoungsModulus, Quantity::kHardness,
                         Quantity::kPureVolume}) {
    if (other == quantity) continue;
    for (const UnitRule& rule : UnitRules(other)) {
      if (!rule.exact && std::string_view(rule.pattern).size() >= 3 &&
          unit_text.find(rule.pattern) != std::string::npos)
        return QuantityName(other);
    }
  }
  if (unit_text.find("mohs") != std::string::npos) return "Mohs hardness";
  if (unit_text.find("rockwell") != std::string::npos) return "Rockwell hardness";
  return nullptr;
}

// ---------------------------------------------------------------------------------------
// The number scanner: numbers, separators ('-', "to", "and"), and everything else as unit
// text. A '-' is a sign only where a number is expected (at the start or after a separator).

struct ScannedText {
  std::vector<double> numbers;
  std::string unit_text;           ///< Unit words and symbols run together: "kg/m^3", "shored".
  std::vector<std::string> words;  ///< The words among them ("shore", "hardness", "d").
};

bool IsIgnoredWord(const std::string& word) {
  static const std::set<std::string> kWords = {
      "about",  "approximately", "approx", "around",  "roughly", "ca",      "circa",
      "between", "from",         "range",  "ranges",  "nearly",  "almost",  "typically",
      "typical", "usually",      "of",     "is",      "estimated", "est",   "value",
      "values", "thick", "thickness", "wall", "walls"};
  return kWords.count(word) > 0;
}

ScannedText ScanQuantityText(const std::string& s) {
  ScannedText out;
  bool expect_number = true;  // a '-' now is a sign
  bool negative = false;
  std::size_t i = 0;
  const std::size_t n = s.size();
  auto previous_char = [&](std::size_t pos) -> char { return pos == 0 ? ' ' : s[pos - 1]; };
  while (i < n) {
    const char c = s[i];
    const bool starts_number = IsDigit(c) || (c == '.' && i + 1 < n && IsDigit(s[i + 1]));
    if (starts_number) {
      const char before = previous_char(i);
      const bool after_caret_minus = before == '-' && i >= 2 && s[i - 2] == '^';
      // Unit exponent: m^3, cm3, m^-3. Only digits: "m.2" is a number after a unit word (the
      // '.' would otherwise never be consumed: fuzz_answer, fuzz/regressions/answer_timeout.txt).
      if (IsDigit(c) && (before == '^' || before == 'm' || after_caret_minus)) {
        while (i < n && IsDigit(s[i])) out.unit_text.push_back(s[i++]);
        continue;
      }
      std::string digits;
      std::size_t j = i;
      while (j < n) {
        if (IsDigit(s[j])) {
          digits.push_back(s[j++]);
        } else if (s[j] == ',' && j + 1 < n && IsDigit(s[j + 1]) && digits.find('.') == std::string::npos) {
          std::size_t run = 0;
          while (j + 1 + run < n && IsDigit(s[j + 1 + run])) ++run;
          if (run == 3) {
            ++j;  // thousands separator: "1,200"
          } else {
            digits.push_back('.');  // decimal comma: "0,5"
            ++j;
          }
        } else {
          break;
        }
      }
      if (j < n && s[j] == '.') {
        digits.push_back('.');
        ++j;
        while (j < n && IsDigit(s[j])) digits.push_back(s[j++]);
      }
      if (j < n && s[j] == 'e') {  // exponent only if digits follow
        std::size_t k = j + 1;
        if (k < n && (s[k] == '-' || s[k] == '+')) ++k;
        if (k < n && IsDigit(s[k])) {
          digits.append(s, j, k - j);
          j = k;
          while (j < n && IsDigit(s[j])) digits.push_back(s[j++]);
        }
      }
      double value = std::strtod(digits.c_str(), nullptr);
      // "1.2 x 10^-3", "1.2*10^3"
      std::size_t k = j;
      while (k < n && s[k] == ' ') ++k;
      if (k < n && (s[k] == 'x' || s[k] == '*')) {
        std::size_t m = k + 1;
        while (m < n && s[m] == ' ') ++m;
        if (s.compare(m, 3, "10^") == 0) {
          m += 3;
          std::size_t exp_begin = m;
          if (m < n && (s[m] == '-' || s[m] == '+')) ++m;
          if (m < n && IsDigit(s[m])) {
            while (m < n && IsDigit(s[m])) ++m;
            value *= std::pow(10.0, std::strtod(s.substr(exp_begin, m - exp_begin).c_str(), nullptr));
            j = m;
          }
        }
      }
      out.numbers.push_back(negative ? -value : value);
      negative = false;
      expect_number = false;
      i = j;
      continue;
    }
    if (c == '-') {
      if (previous_char(i) == '^') {
        out.unit_text.push_back(c);
      } else if (expect_number) {
        // A sign only right before a number: "Shore-D 60" has no negative value.
        std::size_t next = i + 1;
        while (next < n && s[next] == ' ') ++next;
        if (next < n && (IsDigit(s[next]) || s[next] == '.')) negative = !negative;
      } else {
        expect_number = true;  // range separator
      }
      ++i;
      continue;
    }
    if (c == '+') {
      ++i;
      continue;
    }
    if (IsAlpha(c)) {
      std::string word;
      while (i < n && IsAlpha(s[i])) word.push_back(s[i++]);
      if ((word == "to" || word == "and" || word == "through") && !out.numbers.empty()) {
        expect_number = true;
      } else if (!IsIgnoredWord(word)) {
        out.unit_text += word;
        out.words.push_back(word);
      }
      continue;
    }
    if (c == '/' || c == '^') out.unit_text.push_back(c);
    ++i;
  }
  return out;
}

// "0.0003 m^3 (300 cm^3)": a parenthesised restatement must not count as a second number.
// Used only when numbers remain outside the parentheses ("Shore A (40-50)" keeps its own).
std::string RemoveParenthesised(const std::string& s) {
  std::string out;
  int depth = 0;
  for (char c : s) {
    if (c == '(' || c == '[') {
      ++depth;
      out.push_back(' ');
    } else if ((c == ')' || c == ']') && depth > 0) {
      --depth;
      out.push_back(' ');
    } else if (depth == 0) {
      out.push_back(c);
    }
  }
  return out;
}

bool IsValidRange(const Range& range, const Range& bounds) {
  return std::isfinite(range.low) && std::isfinite(range.high) && range.low >= bounds.low &&
         range.high <= bounds.high;
}

QuantityResult CheckBounds(Range range, Quantity quantity, const PhysicalBounds& bounds,
                           std::vector<std::string> warnings) {
  QuantityResult result;
  result.warnings = std::move(warnings);
  if (range.low > range.high) {
    std::swap(range.low, range.high);
    result.warnings.push_back(std::string(QuantityName(quantity)) + " range was written high-low; swapped");
  }
  const Range& limit = bounds.For(quantity);
  if (!IsValidRange(range, limit)) {
    const bool not_positive = range.low <= 0 && quantity != Quantity::kHardness;
    result.reason = std::string(QuantityName(quantity)) + " " + FormatNumber(range.low) +
                    (range.low == range.high ? "" : "-" + FormatNumber(range.high)) +
                    (not_positive ? " is not positive"
                                  : " is outside the physical bounds [" + FormatNumber(limit.low) +
                                        ", " + FormatNumber(limit.high) + "]");
    return result;
  }
  result.range = range;
  return result;
}

QuantityResult Reject(std::string reason) {
  QuantityResult result;
  result.reason = std::move(reason);
  return result;
}

// A JSON value of a quantity: a number, a string, [low, high], {"low":..,"high":..} or
// {"min":..,"max":..}, optionally with a "unit" member.
QuantityResult QuantityFromJson(const json& value, Quantity quantity, const PhysicalBounds& bounds,
                                const std::string& unit_hint = "") {
  const std::string name = QuantityName(quantity);
  if (value.is_number()) {
    if (unit_hint.empty() && quantity != Quantity::kThickness) {  // a bare thickness is in cm
      const double v = value.get<double>();
      return CheckBounds({v, v}, quantity, bounds, {});
    }
    return ParseQuantity(value.dump() + " " + unit_hint, quantity, bounds);
  }
  if (value.is_string()) {
    return ParseQuantity(value.get<std::string>() + (unit_hint.empty() ? "" : " " + unit_hint),
                         quantity, bounds);
  }
  if (value.is_array()) {
    if (value.empty() || value.size() > 2)
      return Reject(name + " must be one value or [low, high], got " + std::to_string(value.size()) + " values");
    std::vector<double> ends;
    std::vector<std::string> warnings;
    for (const json& element : value) {
      if (!element.is_number() && !element.is_string())
        return Reject(name + " range holds a " + std::string(element.type_name()) + ", not a number");
      // Each end on its own; keep the raw value so bounds are checked once on the pair.
      PhysicalBounds unbounded;
      unbounded.density_kg_m3 = unbounded.youngs_modulus_gpa = unbounded.hardness_shore =
          unbounded.friction = unbounded.pure_volume_m3 = unbounded.thickness_m = Range{-1e300, 1e300};
      QuantityResult end = QuantityFromJson(element, quantity, unbounded, unit_hint);
      if (!end.range) return end;
      ends.push_back(end.range->low);
      warnings.insert(warnings.end(), end.warnings.begin(), end.warnings.end());
    }
    return CheckBounds({ends.front(), ends.back()}, quantity, bounds, warnings);
  }
  if (value.is_object()) {
    const json* low = nullptr;
    const json* high = nullptr;
    const json* single = nullptr;
    std::string unit = unit_hint;
    for (auto it = value.begin(); it != value.end(); ++it) {
      const std::string key = Lower(it.key());
      if (key == "low" || key == "min" || key == "minimum" || key == "lower" || key == "from") low = &it.value();
      else if (key == "high" || key == "max" || key == "maximum" || key == "upper" || key == "to") high = &it.value();
      else if (key == "value" || key == "typical" || key == "mean") single = &it.value();
      else if ((key == "unit" || key == "units") && it.value().is_string()) unit = it.value().get<std::string>();
    }
    if (low && high) return QuantityFromJson(json::array({*low, *high}), quantity, bounds, unit);
    if (single) return QuantityFromJson(*single, quantity, bounds, unit);
    return Reject(name + " object has no low/high or min/max members");
  }
  return Reject(name + " is a " + std::string(value.type_name()) + ", not a number or range");
}

// ---------------------------------------------------------------------------------------
// Answer structure

std::string NormaliseKey(std::string_view key) {
  std::string out;
  for (char c : key)
    if (std::isalnum(static_cast<unsigned char>(c))) out.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
  return out;
}

const json* FindMember(const json& object, const std::vector<std::string>& exact_keys,
                       const std::vector<std::string>& contained = {}) {
  for (const std::string& wanted : exact_keys)
    for (auto it = object.begin(); it != object.end(); ++it)
      if (NormaliseKey(it.key()) == wanted) return &it.value();
  for (const std::string& wanted : contained)
    for (auto it = object.begin(); it != object.end(); ++it)
      if (NormaliseKey(it.key()).find(wanted) != std::string::npos) return &it.value();
  return nullptr;
}

// Names are compared lower-case and single-spaced; template echoes ("material 1", "<name>")
// are not materials.
std::optional<std::string> CleanMaterialName(const std::string& raw, std::string* reason) {
  std::string name;
  for (char c : Trim(Lower(raw))) {
    if (std::isspace(static_cast<unsigned char>(c))) {
      if (!name.empty() && name.back() != ' ') name.push_back(' ');
    } else {
      name.push_back(c);
    }
  }
  while (!name.empty() && (name.back() == ' ' || name.back() == '.' || name.back() == ',')) name.pop_back();
  if (name.empty()) {
    *reason = "material with an empty name";
    return std::nullopt;
  }
  if (name.size() > 80) {
    *reason = "material name longer than 80 characters";
    return std::nullopt;
  }
  if (IsDigit(name[0]) || name[0] == '<' || name[0] == '[' || name.rfind("material 1", 0) == 0 ||
      name.rfind("material1", 0) == 0 || name == "material" || name == "name" || name == "...") {
    *reason = "material name " + Excerpt(name) + " looks like a template placeholder";
    return std::nullopt;
  }
  return name;
}

struct MaterialOutcome {
  std::optional<Material> material;
  std::string reason;
  std::vector<std::string> warnings;
};

void AddOptionalProperty(const json* value, Quantity quantity, const PhysicalBounds& bounds,
                         const std::string& material_name, std::optional<Range>* target,
                         std::vector<std::string>* warnings, const std::string& unit_hint = "") {
  if (!value || value->is_null()) return;
  QuantityResult result = QuantityFromJson(*value, quantity, bounds, unit_hint);
  for (const std::string& w : result.warnings) warnings->push_back(material_name + ": " + w);
  if (result.range) {
    *target = result.range;
  } else {
    warnings->push_back(material_name + ": " + QuantityName(quantity) + " ignored: " + result.reason);
  }
}

MaterialOutcome MaterialFromJson(const json& entry, const PhysicalBounds& bounds,
                                 const std::string& name_from_key = "") {
  MaterialOutcome outcome;
  const json* density = nullptr;
  const json* youngs = nullptr;
  const json* hardness = nullptr;
  const json* friction = nullptr;
  const json* thickness = nullptr;
  std::string thickness_unit;  // from the key: "thickness_m", "thickness (cm)", "thickness_mm"
  std::string raw_name = name_from_key;
  if (entry.is_object()) {
    const json* name = FindMember(entry, {"material", "materialname", "name", "type"});
    if (name && !name->is_string()) {
      outcome.reason = "material name is a " + std::string(name->type_name()) + ", not a string";
      return outcome;
    }
    if (name) raw_name = name->get<std::string>();
    density = FindMember(entry, {}, {"density"});
    youngs = FindMember(entry, {}, {"young", "elastic", "modulus"});
    hardness = FindMember(entry, {}, {"hardness", "shore"});
    friction = FindMember(entry, {}, {"friction"});
    for (auto it = entry.begin(); it != entry.end(); ++it) {
      const std::string key = NormaliseKey(it.key());
      if (key.find("thickness") == std::string::npos) continue;
      thickness = &it.value();
      const std::string suffix = key.substr(key.find("thickness") + 9);
      if (suffix == "m" || suffix == "mm" || suffix == "cm" || suffix == "in") thickness_unit = suffix;
      break;
    }
  } else if (!name_from_key.empty()) {
    density = &entry;  // {"wood": "600-800 kg/m^3"}
  } else {
    outcome.reason = "material entry is a " + std::string(entry.type_name()) + ", not an object";
    return outcome;
  }
  if (raw_name.empty()) {
    outcome.reason = "material without a name";
    return outcome;
  }
  std::string reason;
  const std::optional<std::string> name = CleanMaterialName(raw_name, &reason);
  if (!name) {
    outcome.reason = reason;
    return outcome;
  }
  if (!density || density->is_null()) {
    outcome.reason = "material " + Excerpt(*name) + " has no density";
    return outcome;
  }
  QuantityResult density_result = QuantityFromJson(*density, Quantity::kDensity, bounds);
  if (!density_result.range) {
    outcome.reason = "material " + Excerpt(*name) + ": " + density_result.reason;
    return outcome;
  }
  Material material;
  material.name = *name;
  material.density_kg_m3 = *density_result.range;
  for (const std::string& w : density_result.warnings) outcome.warnings.push_back(*name + ": " + w);
  AddOptionalProperty(youngs, Quantity::kYoungsModulus, bounds, *name, &material.youngs_modulus_gpa, &outcome.warnings);
  AddOptionalProperty(hardness, Quantity::kHardness, bounds, *name, &material.hardness_shore, &outcome.warnings);
  AddOptionalProperty(friction, Quantity::kFriction, bounds, *name, &material.friction, &outcome.warnings);
  AddOptionalProperty(thickness, Quantity::kThickness, bounds, *name, &material.thickness_m, &outcome.warnings,
                      thickness_unit);
  outcome.material = std::move(material);
  return outcome;
}

// Collects valid materials; one bad material is dropped with a warning, not the answer.
bool AddMaterials(std::vector<MaterialOutcome> outcomes, const ParseOptions& options,
                  ParseResult* result) {
  std::string first_reason;
  std::set<std::string> seen;
  for (MaterialOutcome& outcome : outcomes) {
    result->warnings.insert(result->warnings.end(), outcome.warnings.begin(), outcome.warnings.end());
    if (!outcome.material) {
      if (first_reason.empty()) first_reason = outcome.reason;
      result->warnings.push_back("dropped " + outcome.reason);
      continue;
    }
    if (!seen.insert(outcome.material->name).second) {
      result->warnings.push_back("dropped duplicate material " + Excerpt(outcome.material->name));
      continue;
    }
    if (result->answer.materials.size() >= options.max_materials) {
      result->warnings.push_back("dropped material " + Excerpt(outcome.material->name) + ": more than " +
                                 std::to_string(options.max_materials) + " materials");
      continue;
    }
    result->answer.materials.push_back(std::move(*outcome.material));
  }
  if (result->answer.materials.empty()) {
    result->reason = outcomes.empty() ? "the answer lists no materials"
                                      : "no valid material in the answer (" + first_reason + ")";
    return false;
  }
  return true;
}

bool CheckPureVolume(const json* value, const ParseOptions& options, ParseResult* result) {
  if (!value || value->is_null()) {
    if (options.require_pure_volume) {
      result->reason = "the answer gives no pure volume";
      return false;
    }
    result->warnings.push_back("the answer gives no pure volume");
    return true;
  }
  QuantityResult volume = QuantityFromJson(*value, Quantity::kPureVolume, options.bounds);
  if (!volume.range) {
    result->reason = volume.reason;
    return false;
  }
  result->warnings.insert(result->warnings.end(), volume.warnings.begin(), volume.warnings.end());
  if (volume.range->low != volume.range->high)
    result->warnings.push_back("pure volume given as a range; used its midpoint");
  result->answer.pure_volume_m3 = volume.range->Mid();
  return true;
}

// The optional object size (materials.h, ObjectSizeFromJson): a bad one is a warning, never a
// rejection, since older prompts do not ask for it.
void AddObjectSize(const json& root, ParseResult* result) {
  const json* value = FindMember(root, {"objectsizem", "objectsize", "sizem", "size", "dimensionsm", "dimensions"});
  if (!value) return;
  std::string reason;
  ObjectSize size = ObjectSizeFromJson(*value, &reason, &result->warnings);
  if (size.Empty()) {
    result->warnings.push_back(reason + "; no object size");
    return;
  }
  result->answer.object_size = size;
}

// Interprets a parsed JSON value as an answer. Returns false with result->reason set.
bool AnswerFromJson(const json& root, const ParseOptions& options, ParseResult* result) {
  std::vector<MaterialOutcome> outcomes;
  if (root.is_array()) {  // a bare list of materials
    for (const json& entry : root) outcomes.push_back(MaterialFromJson(entry, options.bounds));
    if (!AddMaterials(std::move(outcomes), options, result)) return false;
    return CheckPureVolume(nullptr, options, result);
  }
  if (!root.is_object()) {
    result->reason = "the answer's JSON is a " + std::string(root.type_name()) + ", not an object";
    return false;
  }
  if (const json* provenance = FindMember(root, {"provenance"}); provenance && provenance->is_string())
    result->embedded_provenance = provenance->get<std::string>();
  if (const json* description = FindMember(root, {"description", "caption", "objectdescription", "object"})) {
    if (description->is_string()) {
      result->answer.description = Trim(description->get<std::string>());
    } else {
      result->warnings.push_back("description is a " + std::string(description->type_name()) + ", not a string; ignored");
    }
  } else {
    result->warnings.push_back("the answer gives no description");
  }
  const json* materials = FindMember(
      root, {"materials", "candidatematerials", "materiallist", "parts", "components", "subparts"},
      {"material"});
  if (!materials) {
    result->reason = "the answer's JSON has no \"materials\" member";
    return false;
  }
  if (materials->is_array()) {
    for (const json& entry : *materials) {
      if (entry.is_string()) {  // ["wood: 600-800 kg/m^3", ...]
        const std::string text = entry.get<std::string>();
        const std::size_t colon = text.find(':');
        if (colon == std::string::npos) {
          outcomes.push_back({std::nullopt, "material entry " + Excerpt(text) + " has no density", {}});
        } else {
          outcomes.push_back(MaterialFromJson(json(text.substr(colon + 1)), options.bounds, text.substr(0, colon)));
        }
      } else {
        outcomes.push_back(MaterialFromJson(entry, options.bounds));
      }
    }
  } else if (materials->is_object()) {
    for (auto it = materials->begin(); it != materials->end(); ++it)
      outcomes.push_back(MaterialFromJson(it.value(), options.bounds, it.key()));
  } else {
    result->reason = "\"materials\" is a " + std::string(materials->type_name()) + ", not a list";
    return false;
  }
  if (!AddMaterials(std::move(outcomes), options, result)) return false;
  AddObjectSize(root, result);
  return CheckPureVolume(FindMember(root, {"purevolume", "purevolumem3", "volume", "volumem3"}, {"volume"}),
                         options, result);
}

// Candidate JSON texts in the order a model is most likely to have meant them: fenced
// blocks, the whole answer, then every balanced {...} or [...] found in the prose.
std::vector<std::string> JsonCandidates(std::string_view text) {
  std::vector<std::string> candidates;
  std::size_t pos = 0;
  while ((pos = text.find("```", pos)) != std::string_view::npos) {
    std::size_t body = text.find('\n', pos + 3);
    if (body == std::string_view::npos) break;
    const std::size_t end = text.find("```", body);
    if (end == std::string_view::npos) {  // unterminated fence (cut-off answer)
      candidates.emplace_back(text.substr(body + 1));
      break;
    }
    candidates.emplace_back(text.substr(body + 1, end - body - 1));
    pos = end + 3;
  }
  candidates.emplace_back(text);
  constexpr int kMaxStarts = 64;  // bounds the work on long prose
  int starts = 0;
  for (std::size_t begin = 0; begin < text.size() && starts < kMaxStarts; ++begin) {
    const char open = text[begin];
    if (open != '{' && open != '[') continue;
    ++starts;
    const char close = open == '{' ? '}' : ']';
    int depth = 0;
    bool in_string = false;
    for (std::size_t i = begin; i < text.size(); ++i) {
      const char c = text[i];
      if (in_string) {
        if (c == '\\') ++i;
        else if (c == '"') in_string = false;
      } else if (c == '"') {
        in_string = true;
      } else if (c == open) {
        ++depth;
      } else if (c == close && --depth == 0) {
        candidates.emplace_back(text.substr(begin, i - begin + 1));
        begin = i;  // the next candidate starts after this one, not inside it
        break;
      }
    }
  }
  return candidates;
}

// Models often leave a trailing comma before } or ]; strict JSON refuses it.
std::string RemoveTrailingCommas(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  bool in_string = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      out.push_back(c);
      if (c == '\\' && i + 1 < text.size()) out.push_back(text[++i]);
      else if (c == '"') in_string = false;
      continue;
    }
    if (c == '"') in_string = true;
    if (c == ',') {
      std::size_t j = i + 1;
      while (j < text.size() && std::isspace(static_cast<unsigned char>(text[j]))) ++j;
      if (j < text.size() && (text[j] == '}' || text[j] == ']')) continue;
    }
    out.push_back(c);
  }
  return out;
}

// The legacy NeRF2Physics list: "(wood: 600-800 kg/m^3);(steel: 7800-8000 kg/m^3)".
bool ParseLegacyList(std::string_view text, const ParseOptions& options, ParseResult* result) {
  std::vector<MaterialOutcome> outcomes;
  std::string item;
  std::vector<std::string> items;
  for (char c : text) {
    if (c == ';' || c == '\n') {
      items.push_back(item);
      item.clear();
    } else {
      item.push_back(c);
    }
  }
  items.push_back(item);
  for (std::string& raw : items) {
    std::string entry = Trim(raw);
    // Tolerate list bullets ("- ", "* ", "1. ") in front of "(name: value)".
    std::size_t open = entry.find('(');
    const std::size_t colon = entry.find(':');
    if (colon == std::string::npos) continue;
    if (open != std::string::npos && open < colon) entry = entry.substr(open + 1);
    else if (entry.rfind("- ", 0) == 0 || entry.rfind("* ", 0) == 0) entry = entry.substr(2);
    const std::size_t name_end = entry.find(':');
    std::string name = Trim(entry.substr(0, name_end));
    // JSON punctuation in the name: a line of broken JSON ('{"description": "mug", ...'), not
    // a "(name: value)" entry; taking it would name a material '{"description"'.
    if (name.find_first_of("{}[]\"") != std::string::npos) continue;
    std::string value = Trim(entry.substr(name_end + 1));
    if (!value.empty() && value.back() == ')') value.pop_back();
    if (value.find_first_of("0123456789") == std::string::npos) continue;  // prose with a colon
    outcomes.push_back(MaterialFromJson(json(value), options.bounds, name));
  }
  if (outcomes.empty()) return false;
  result->legacy_list = true;
  if (!AddMaterials(std::move(outcomes), options, result)) return true;  // recognised, rejected
  CheckPureVolume(nullptr, options, result);
  return true;
}

}  // namespace

const char* QuantityName(Quantity quantity) {
  switch (quantity) {
    case Quantity::kDensity: return "density";
    case Quantity::kYoungsModulus: return "Young's modulus";
    case Quantity::kHardness: return "hardness";
    case Quantity::kFriction: return "friction";
    case Quantity::kPureVolume: return "pure volume";
    case Quantity::kThickness: return "thickness";
  }
  return "value";
}

const Range& PhysicalBounds::For(Quantity quantity) const {
  switch (quantity) {
    case Quantity::kDensity: return density_kg_m3;
    case Quantity::kYoungsModulus: return youngs_modulus_gpa;
    case Quantity::kHardness: return hardness_shore;
    case Quantity::kFriction: return friction;
    case Quantity::kPureVolume: return pure_volume_m3;
    case Quantity::kThickness: return thickness_m;
  }
  return density_kg_m3;
}

QuantityResult ParseQuantity(std::string_view text, Quantity quantity, const PhysicalBounds& bounds) {
  const std::string name = QuantityName(quantity);
  if (text.size() > 200) return Reject(name + " text longer than 200 characters");
  const std::string normalised = NormaliseQuantityText(text);
  ScannedText scanned = ScanQuantityText(RemoveParenthesised(normalised));
  if (scanned.numbers.empty()) scanned = ScanQuantityText(normalised);
  if (scanned.numbers.empty()) return Reject("no number in " + name + " " + Excerpt(text));
  std::vector<std::string> warnings;
  if (scanned.numbers.size() > 2)
    warnings.push_back("more than two numbers in " + name + " " + Excerpt(text) + "; used the first two");
  Range range{scanned.numbers[0], scanned.numbers.size() > 1 ? scanned.numbers[1] : scanned.numbers[0]};
  // "Shore hardness D 60", "Shore-D": a lone "d" word next to "shore" means the D scale.
  if (quantity == Quantity::kHardness && scanned.unit_text.find("shored") == std::string::npos &&
      std::find(scanned.words.begin(), scanned.words.end(), "d") != scanned.words.end())
    scanned.unit_text = "shored";
  if (quantity == Quantity::kThickness && scanned.unit_text.find_first_of("^0123456789") != std::string::npos)
    return Reject(name + " " + Excerpt(text) + " is not given in a unit of length");
  if (quantity != Quantity::kFriction) {
    if (const UnitRule* unit = MatchUnit(scanned.unit_text, quantity)) {
      // Shore D values already on the shared scale (> 100) are not shifted twice.
      if (unit->offset == 0 || range.high <= 100) {
        range.low = range.low * unit->scale + unit->offset;
        range.high = range.high * unit->scale + unit->offset;
      }
    } else if (const char* foreign = ForeignUnit(scanned.unit_text, quantity)) {
      return Reject(name + " " + Excerpt(text) + " is given in a unit of " + foreign);
    } else if (quantity == Quantity::kThickness) {
      // No length unit: the NeRF2Physics thickness prompt asks centimetres.
      range.low *= 1e-2;
      range.high *= 1e-2;
      warnings.push_back("thickness " + Excerpt(text) + " has no unit; taken as centimetres");
    } else if (!scanned.unit_text.empty()) {
      // Not silent: the value is read in the unit the prompt asks for.
      warnings.push_back(name + " " + Excerpt(text) + ": unit '" + scanned.unit_text +
                         "' not recognised; taken as " + PromptUnit(quantity));
    }
  }
  return CheckBounds(range, quantity, bounds, std::move(warnings));
}

ParseResult ParseMaterialsAnswer(std::string_view text, const ParseOptions& options) {
  ParseResult result;
  if (text.size() > options.max_answer_bytes) {
    result.reason = "the answer is " + std::to_string(text.size()) + " bytes, more than the " +
                    std::to_string(options.max_answer_bytes) + " accepted";
    return result;
  }
  if (Trim(text).empty()) {
    result.reason = "the answer is empty";
    return result;
  }
  std::string json_reason;
  for (const std::string& candidate : JsonCandidates(text)) {
    json root = json::parse(candidate, nullptr, /*allow_exceptions=*/false, /*ignore_comments=*/true);
    if (root.is_discarded()) root = json::parse(RemoveTrailingCommas(candidate), nullptr, false, true);
    if (root.is_discarded() || !(root.is_object() || root.is_array())) continue;
    ParseResult attempt;
    if (AnswerFromJson(root, options, &attempt)) {
      attempt.ok = true;
      return attempt;
    }
    if (json_reason.empty()) json_reason = attempt.reason;
  }
  if (!json_reason.empty()) {
    result.reason = json_reason;
    return result;
  }
  ParseResult legacy;
  if (ParseLegacyList(text, options, &legacy)) {
    legacy.ok = legacy.reason.empty();
    return legacy;
  }
  result.reason = "no JSON object and no (material: low-high unit) list in the answer " + Excerpt(text);
  return result;
}

}  // namespace pugs::vlm
