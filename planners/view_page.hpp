#pragma once
/// \file
/// The self-contained HTML page of planning::trajectoryView and stateView (viewer.hpp, built in
/// viewer.cpp): the template planners/viewer.html (built into the library), three.js and its
/// OrbitControls from Debian's libjs-three inlined, and the scene's data as one JSON document
/// (strings not UTF-8 written with U+FFFD). Private to cannula::planning.
///
/// The data (format "cannula-view", version 1; every length in the scene's unit, world frame):
///
///     {"format": "cannula-view", "version": 1, "title": .., "length_unit": "mm",
///      "world_from_base": 4x4 row-major, "camera_direction": [x, y, z] or null,
///      "robot": {"name": .., "length": .., "tubes": [{"name", "radius", "colour": [r, g, b]}]},
///      "meshes": [{"name", "role": "lumen"|"obstacle", "triangles", "positions": F32,
///                  "indices": U32}],
///      "octrees": [{"name", "world_from_tree": 4x4, "centres": F32, "sizes": F32}],
///      "target": {"position", "tolerance", "direction" (or null), "angular_tolerance_deg"} or
///                null,
///      "limits": {"clearance", "min_margin"},
///      "states": {"count": N, "times": F64 (s), "offsets": U32 (N + 1), "points": F32 (3 per
///                 point), "ends": U32 (N x tubes), "clearance": F32 (+inf: no obstacle),
///                 "margin": F32, "closest_robot": F32 (3 N), "closest_obstacle": F32 (3 N)}}
///
/// F32, F64, U32: the values' little-endian bytes in base64 (RFC 4648, OpenSSL's
/// EVP_EncodeBlock). State k's backbone is points offsets[k] to offsets[k+1] - 1 from the base to
/// the tip; tube i's surface runs over the first ends[k * tubes + i] of them (0 when it is still
/// inside the base).

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace cannula::planning::detail {

/// The values' little-endian bytes in base64.
std::string base64Floats(const std::vector<float>& values);
std::string base64Doubles(const std::vector<double>& values);
std::string base64Indices(const std::vector<std::uint32_t>& values);

/// The page for `data` (the layout above). Throws cannula::Error naming the file when three.js
/// or OrbitControls is not in threeJsDirectory() (with what to install).
std::string viewerPage(const nlohmann::json& data);

}  // namespace cannula::planning::detail
