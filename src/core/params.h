// Typed `--set key=value` options. Every read records the effective value (default or
// given), so run JSON lists every parameter; keys never read are an error (no silent typos).
#pragma once
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace restir {

class Params {
 public:
  /// Parses "key=value"; throws InputError on a malformed entry or a repeated key.
  void setFromString(const std::string& keyEqualsValue);
  void set(const std::string& key, const std::string& value) { given_[key] = value; }
  bool has(const std::string& key) const { return given_.count(key) != 0; }

  double getFloat(const std::string& key, double def, double lo = -1e300, double hi = 1e300);
  int64_t getInt(const std::string& key, int64_t def, int64_t lo = INT64_MIN, int64_t hi = INT64_MAX);
  bool getBool(const std::string& key, bool def);
  /// A string restricted to `choices` (when not empty).
  std::string getString(const std::string& key, const std::string& def, const std::vector<std::string>& choices = {});

  /// Throws InputError naming the first given key that no code read.
  void checkAllUsed() const;
  /// Effective values of every key read so far.
  nlohmann::json used() const;

 private:
  const std::string* find(const std::string& key);
  std::map<std::string, std::string> given_;
  std::map<std::string, nlohmann::json> used_;
};

}  // namespace restir
