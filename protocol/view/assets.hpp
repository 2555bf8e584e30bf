#pragma once
// The live view's files, embedded in the binary at build time (page, script,
// style, and three.js from the npm package pinned by package-lock.json), so
// laminad serves them itself and the browser needs no network.

#include <optional>
#include <string_view>

namespace lamina::protocol::view {

struct Asset {
  std::string_view content_type;
  std::string_view bytes;
};

/// The asset at a URL path: "/" is the page, "/view/..." the rest.
/// nullopt for anything else.
std::optional<Asset> find_asset(std::string_view url_path) noexcept;

}  // namespace lamina::protocol::view
