// Class maps (schemas/classes.proto) loaded for lookup: raw dataset name -> class id.
// Thread-safety: immutable after Load; share freely.
#pragma once

#include <string>
#include <unordered_map>

#include "lib/core/hash.h"
#include "lib/core/status.h"
#include "schemas/classes.pb.h"

namespace hs {

class ClassMapIndex {
 public:
  // Parses and checks (every alias names a listed class, no raw name twice); errors name the
  // file.
  static StatusOr<ClassMapIndex> Load(const std::string& path);
  static StatusOr<ClassMapIndex> FromProto(const holiscene::ClassMap& map, const std::string& source);

  // 1-based class id of a raw name; 0 when it is not one of the classes.
  int ClassOf(const std::string& raw_name) const;
  bool IsLayout(const std::string& raw_name) const;
  const std::string& ClassName(int id) const { return map_.classes(id - 1); }
  int num_classes() const { return map_.classes_size(); }
  const holiscene::ClassMap& proto() const { return map_; }
  // Hash of the map's canonical text: what a stage key records for it.
  Hash128 fingerprint() const { return fingerprint_; }

 private:
  holiscene::ClassMap map_;
  std::unordered_map<std::string, int> class_of_;
  std::unordered_map<std::string, bool> layout_;
  Hash128 fingerprint_;
};

}  // namespace hs
