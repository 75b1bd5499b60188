#include "lib/pipeline/class_map.h"

#include <fmt/format.h>

#include "lib/core/proto_text.h"

namespace hs {

StatusOr<ClassMapIndex> ClassMapIndex::Load(const std::string& path) {
  holiscene::ClassMap map;
  HS_RETURN_IF_ERROR(ParseTextProtoFile(path, &map));
  return FromProto(map, path);
}

StatusOr<ClassMapIndex> ClassMapIndex::FromProto(const holiscene::ClassMap& map,
                                                 const std::string& source) {
  ClassMapIndex index;
  index.map_ = map;
  std::unordered_map<std::string, int> id_of;
  for (int i = 0; i < map.classes_size(); ++i)
    if (!id_of.emplace(map.classes(i), i + 1).second)
      return Status::InvalidArgument(
          fmt::format("{}: class '{}' listed twice", source, map.classes(i)));
  for (const auto& alias : map.aliases()) {
    auto it = id_of.find(alias.class_name());
    if (it == id_of.end())
      return Status::InvalidArgument(fmt::format("{}: alias '{}' names unknown class '{}'", source,
                                                 alias.raw(), alias.class_name()));
    if (!index.class_of_.emplace(alias.raw(), it->second).second)
      return Status::InvalidArgument(fmt::format("{}: raw name '{}' mapped twice", source, alias.raw()));
  }
  for (const std::string& l : map.layout()) index.layout_[l] = true;
  index.fingerprint_ = HashBytes128(CanonicalText(map));
  return index;
}

int ClassMapIndex::ClassOf(const std::string& raw_name) const {
  auto it = class_of_.find(raw_name);
  return it == class_of_.end() ? 0 : it->second;
}

bool ClassMapIndex::IsLayout(const std::string& raw_name) const { return layout_.count(raw_name) > 0; }

}  // namespace hs
