#include "engine/render/photometric_json.h"

#include <nlohmann/json.hpp>

#include "io/atomic_file.h"
#include "io/json_reader.h"

namespace soffit {

using J = nlohmann::ordered_json;

std::string PhotometricToJson(const StoredPhotometric& stored, const Alignment& alignment,
                              const std::vector<Camera>& cameras) {
  const PhotometricModel& m = stored.model;
  J doc;
  doc["format"] = kPhotometricFormat;
  doc["version"] = kPhotometricFormatVersion;
  doc["fingerprint"] = stored.fingerprint;
  doc["model"] =
      "recorded = gain[c] * V(r) * light; V(r) = exp(b1 r^2 + b2 r^4 + b3 r^6), r = distance "
      "from the principal point / half the frame diagonal; linear light";
  J cams = J::array();
  for (size_t c = 0; c < m.cameras.size(); ++c) {
    const auto& b = m.cameras[c].log_coeffs;
    cams.push_back({{"index", c},
                    {"id", c < cameras.size() ? cameras[c].id : std::string()},
                    {"vignetting", {b[0], b[1], b[2]}},
                    {"corner_attenuation", m.cameras[c].Attenuation(1.0)}});
  }
  doc["cameras"] = std::move(cams);
  J images = J::array();
  for (size_t i = 0; i < m.gains.size(); ++i) {
    images.push_back({{"index", i},
                      {"path", i < alignment.images.size() ? alignment.images[i].path : ""},
                      {"gain", {m.gains[i].x(), m.gains[i].y(), m.gains[i].z()}}});
  }
  doc["images"] = std::move(images);
  const PhotometricSummary& s = stored.summary;
  doc["summary"] = {{"images", s.images},
                    {"images_unconstrained", s.images_unconstrained},
                    {"pairs", s.pairs},
                    {"points", s.points},
                    {"points_per_pair", s.points_per_pair},
                    {"rms_log_ratio_before", s.rms_before},
                    {"rms_log_ratio_after", s.rms_after},
                    {"iterations", s.iterations},
                    {"seconds", s.seconds}};
  return doc.dump(1) + "\n";
}

Status SavePhotometric(const StoredPhotometric& stored, const Alignment& alignment,
                       const std::vector<Camera>& cameras, const std::filesystem::path& path) {
  return WriteFileAtomically(path, PhotometricToJson(stored, alignment, cameras));
}

Result<StoredPhotometric> ParsePhotometric(const std::string& text, const std::string& name,
                                           int images, int cameras) {
  Result<nlohmann::json> parsed = ParseJsonText(text, name);
  if (!parsed.ok()) return parsed.status();
  const nlohmann::json doc = std::move(parsed).value();
  try {
    const JsonField root(&doc, name, "");
    root.ExpectObject();
    if (root["format"].String() != kPhotometricFormat) {
      root["format"].Fail(std::string("expected \"") + kPhotometricFormat + "\"");
    }
    if (root["version"].Integer() != kPhotometricFormatVersion) {
      root["version"].Fail("unsupported version (this soffit reads version 1)");
    }
    StoredPhotometric out;
    out.fingerprint = root["fingerprint"].String();
    const JsonField cams = root["cameras"];
    if (static_cast<int>(cams.size()) != cameras) {
      cams.Fail("expected " + std::to_string(cameras) + " cameras, got " +
                std::to_string(cams.size()));
    }
    for (size_t c = 0; c < cams.size(); ++c) {
      const JsonField v = cams[c]["vignetting"];
      if (v.size() != 3) v.Fail("expected 3 numbers");
      out.model.cameras.push_back({{v[0].Number(), v[1].Number(), v[2].Number()}});
    }
    const JsonField ims = root["images"];
    if (static_cast<int>(ims.size()) != images) {
      ims.Fail("expected " + std::to_string(images) + " images, got " + std::to_string(ims.size()));
    }
    for (size_t i = 0; i < ims.size(); ++i) {
      const JsonField g = ims[i]["gain"];
      if (g.size() != 3) g.Fail("expected 3 numbers");
      const Eigen::Vector3d gain(g[0].Number(), g[1].Number(), g[2].Number());
      if (!(gain.minCoeff() > 0)) g.Fail("gains must be > 0");
      out.model.gains.push_back(gain);
    }
    if (root.has("summary")) {
      const JsonField s = root["summary"];
      out.summary.images = static_cast<int>(s.IntegerOr("images", 0));
      out.summary.images_unconstrained = static_cast<int>(s.IntegerOr("images_unconstrained", 0));
      out.summary.pairs = static_cast<int>(s.IntegerOr("pairs", 0));
      out.summary.points = s.IntegerOr("points", 0);
      out.summary.points_per_pair = s.NumberOr("points_per_pair", 0);
      out.summary.rms_before = s.NumberOr("rms_log_ratio_before", 0);
      out.summary.rms_after = s.NumberOr("rms_log_ratio_after", 0);
      out.summary.iterations = static_cast<int>(s.IntegerOr("iterations", 0));
      out.summary.seconds = s.NumberOr("seconds", 0);
    }
    return out;
  } catch (const StatusError& e) {
    return e.status();
  }
}

Result<StoredPhotometric> LoadPhotometric(const std::filesystem::path& path, int images,
                                          int cameras) {
  Result<std::string> text = ReadSmallFile(path);
  if (!text.ok()) return text.status();
  return ParsePhotometric(*text, path.string(), images, cameras);
}

}  // namespace soffit
