#include "tools/report/run_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include "io/atomic_file.h"
#include "io/canvas.h"

namespace soffit {
namespace {

const char* kStripColours[] = {"#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4",
                               "#46b0b0", "#f032e6", "#8cb60c", "#d08080", "#008080"};

const char* StripColour(int strip) { return kStripColours[((strip % 10) + 10) % 10]; }

std::string Escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '<') out += "&lt;";
    else if (c == '>') out += "&gt;";
    else if (c == '&') out += "&amp;";
    else if (c == '"') out += "&quot;";
    else out += c;
  }
  return out;
}

std::string Num(double v, int precision = 3) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*g", precision, v);
  return buf;
}

std::string Mib(int64_t bytes) { return Num(bytes / 1048576.0, 4) + " MiB"; }

// The frame's corners on the canvas (pixel corners of the undistorted frame: close enough for
// a map at a few hundred pixels across).
std::vector<Eigen::Vector2d> FootprintOf(const AlignedImage& im, const Camera& c) {
  std::vector<Eigen::Vector2d> out;
  for (const Eigen::Vector2d& p : {Eigen::Vector2d(0, 0), Eigen::Vector2d(c.width - 1, 0),
                                   Eigen::Vector2d(c.width - 1, c.height - 1),
                                   Eigen::Vector2d(0, c.height - 1)}) {
    out.push_back(ApplyHomography(im.canvas_from_image, p));
  }
  return out;
}

std::string FootprintMap(const Survey& survey, const Alignment& a) {
  const double w = 860, scale = w / std::max<double>(1, a.canvas.width);
  const double h = std::max(60.0, a.canvas.height * scale);
  std::ostringstream svg;
  svg << "<svg width=\"" << w << "\" height=\"" << h << "\" viewBox=\"0 0 " << w << " " << h
      << "\" style=\"background:#fafafa;border:1px solid #ccc\">";
  for (const AlignedImage& im : a.images) {
    if (!im.placed) continue;
    svg << "<polygon fill=\"" << StripColour(im.strip) << "\" fill-opacity=\"0.08\" stroke=\""
        << StripColour(im.strip) << "\" stroke-width=\"0.8\" points=\"";
    for (const Eigen::Vector2d& p : FootprintOf(im, survey.cameras[im.camera])) {
      svg << Num(p.x() * scale, 5) << "," << Num(p.y() * scale, 5) << " ";
    }
    svg << "\"><title>" << Escape(im.path) << " (strip " << im.strip << ", order " << im.order
        << ")</title></polygon>";
  }
  svg << "</svg>";
  return svg.str();
}

std::string Histogram(const std::vector<double>& values, const std::string& unit) {
  if (values.empty()) return "<p>No values.</p>";
  const int bins = 24;
  const double top = std::max(1e-9, *std::max_element(values.begin(), values.end()));
  std::vector<int> count(bins, 0);
  for (double v : values) ++count[std::min(bins - 1, static_cast<int>(v / top * bins))];
  const int most = *std::max_element(count.begin(), count.end());
  const double w = 600, h = 160, bw = w / bins;
  std::ostringstream svg;
  svg << "<svg width=\"" << w << "\" height=\"" << h + 30 << "\">";
  for (int b = 0; b < bins; ++b) {
    const double bh = most ? h * count[b] / most : 0;
    svg << "<rect x=\"" << b * bw + 1 << "\" y=\"" << h - bh << "\" width=\"" << bw - 2
        << "\" height=\"" << bh << "\" fill=\"#4363d8\"><title>" << Num(top * b / bins) << "-"
        << Num(top * (b + 1) / bins) << " " << unit << ": " << count[b] << "</title></rect>";
  }
  svg << "<text x=\"0\" y=\"" << h + 20 << "\" font-size=\"12\">0</text><text x=\"" << w - 80
      << "\" y=\"" << h + 20 << "\" font-size=\"12\">" << Num(top) << " " << unit << "</text>";
  svg << "</svg>";
  return svg.str();
}

// One polyline per strip: value against order.
std::string AlongStrips(const std::map<int, std::map<int, double>>& by_strip,
                        const std::string& unit) {
  double top = 1e-9;
  int last = 1;
  for (const auto& [strip, points] : by_strip) {
    for (const auto& [order, v] : points) top = std::max(top, v), last = std::max(last, order);
  }
  const double w = 600, h = 160;
  std::ostringstream svg;
  svg << "<svg width=\"" << w << "\" height=\"" << h + 30 << "\">";
  svg << "<line x1=\"0\" y1=\"" << h << "\" x2=\"" << w << "\" y2=\"" << h
      << "\" stroke=\"#999\"/>";
  for (const auto& [strip, points] : by_strip) {
    svg << "<polyline fill=\"none\" stroke=\"" << StripColour(strip) << "\" points=\"";
    for (const auto& [order, v] : points) {
      svg << Num(w * order / last, 5) << "," << Num(h - h * v / top, 5) << " ";
    }
    svg << "\"><title>strip " << strip << "</title></polyline>";
  }
  svg << "<text x=\"0\" y=\"" << h + 20 << "\" font-size=\"12\">order 0 .. " << last
      << " (max " << Num(top) << " " << unit << ")</text></svg>";
  return svg.str();
}

struct PairStats {
  int planned = 0, matched = 0, used = 0;
};

}  // namespace

nlohmann::json ReportJson(const RunReport& r) {
  const Alignment& a = *r.alignment;
  nlohmann::json j;
  j["format"] = "soffit-report";
  j["version"] = 1;
  j["title"] = r.title;
  j["settings"] = r.settings;
  nlohmann::json stages = nlohmann::json::array();
  for (const StageRecord& s : r.stages) {
    stages.push_back({{"name", s.name}, {"seconds", s.seconds},
                      {"peak_rss_bytes", s.peak_rss_bytes},
                      {"resident_after_bytes", s.resident_after_bytes}, {"reused", s.reused},
                      {"detail", s.detail}});
  }
  j["stages"] = stages;
  int placed = 0;
  nlohmann::json left_out = nlohmann::json::array();
  for (const AlignedImage& im : a.images) {
    if (im.placed) ++placed;
    else left_out.push_back({{"index", im.index}, {"path", im.path}, {"reason", im.reason}});
  }
  // Bad files never reach the alignment; they are listed first, with no index.
  nlohmann::json skipped = nlohmann::json::array();
  for (const SkippedImage& s : r.skipped) {
    skipped.push_back({{"path", s.path}, {"reason", "bad image file, skipped: " + s.reason}});
  }
  left_out.insert(left_out.begin(), skipped.begin(), skipped.end());
  j["images"] = {{"total", a.images.size() + r.skipped.size()},
                 {"placed", placed},
                 {"skipped", r.skipped.size()},
                 {"left_out", left_out}};
  std::map<std::string, PairStats> by_kind;
  std::vector<double> rms;
  for (const PairResidual& p : a.pairs) {
    PairStats& s = by_kind[PairKindName(p.kind)];
    ++s.planned;
    if (p.matches > 0) ++s.matched;
    if (p.used) {
      ++s.used;
      rms.push_back(p.rms_px);
    }
  }
  nlohmann::json pairs = nlohmann::json::object();
  for (const auto& [kind, s] : by_kind) {
    pairs[kind] = {{"planned", s.planned}, {"matched", s.matched}, {"used", s.used}};
  }
  j["pairs"] = pairs;
  j["loop_closures"] = a.loop_closures;
  std::sort(rms.begin(), rms.end());
  j["pair_rms_px"] = rms.empty() ? nlohmann::json(nullptr)
                                 : nlohmann::json{{"median", rms[rms.size() / 2]},
                                                  {"p95", rms[rms.size() * 95 / 100]},
                                                  {"max", rms.back()}};
  j["canvas"] = {{"width", a.canvas.width}, {"height", a.canvas.height},
                 {"gsd_mm", a.canvas.gsd_m * 1000}, {"u_min_m", a.canvas.plane.u_min},
                 {"v_min_m", a.canvas.plane.v_min}};
  if (r.truth) {
    const RegistrationReport& t = *r.truth;
    j["truth"] = {{"registration_median_px", t.registration.median_px},
                  {"registration_p95_px", t.registration.p95_px},
                  {"registration_max_px", t.registration.max_px},
                  {"absolute_median_px", t.absolute.median_px},
                  {"max_drift_px_per_100_frames", t.max_drift_slope_px_per_100_frames}};
  }
  j["cracks"] = r.cracks;
  nlohmann::json outputs = nlohmann::json::object();
  for (const auto& [what, path] : r.outputs) outputs[what] = path;
  j["outputs"] = outputs;
  return j;
}

std::string ReportHtml(const RunReport& r) {
  const Alignment& a = *r.alignment;
  const nlohmann::json j = ReportJson(r);
  std::ostringstream h;
  h << "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>"
    << Escape(r.title) << " - soffit report</title><style>"
    << "body{font:14px/1.45 system-ui,sans-serif;margin:24px auto;max-width:920px;color:#222}"
    << "table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ccc;padding:3px 8px;"
    << "text-align:left}th{background:#f0f0f0}h2{margin-top:28px;border-bottom:1px solid #ddd}"
    << "</style></head><body>";
  h << "<h1>" << Escape(r.title) << "</h1>";

  h << "<h2>Outputs</h2><table>";
  for (const auto& [what, path] : r.outputs) {
    h << "<tr><td>" << Escape(what) << "</td><td><a href=\"" << Escape(path) << "\">"
      << Escape(path) << "</a></td></tr>";
  }
  h << "</table>";

  h << "<h2>Stages</h2><table><tr><th>stage</th><th>time</th><th>peak RSS</th>"
       "<th>resident after</th><th></th></tr>";
  for (const StageRecord& s : r.stages) {
    h << "<tr><td>" << Escape(s.name) << "</td><td>" << Num(s.seconds, 4) << " s</td><td>"
      << Mib(s.peak_rss_bytes) << "</td><td>" << Mib(s.resident_after_bytes) << "</td><td>"
      << (s.reused ? "reused from checkpoint; " : "")
      << Escape(s.detail) << "</td></tr>";
  }
  h << "</table>";

  h << "<h2>Settings</h2><table>";
  for (const auto& [key, value] : r.settings.items()) {
    h << "<tr><td>" << Escape(key) << "</td><td>" << Escape(value.dump()) << "</td></tr>";
  }
  h << "</table>";

  h << "<h2>Images</h2><p>" << j["images"]["placed"].get<int>() << " of " << a.images.size()
    << " images placed on a canvas of " << a.canvas.width << " x " << a.canvas.height
    << " pixels (" << Num(a.canvas.width * static_cast<double>(a.canvas.height) / 1e9, 3)
    << " gigapixels) at " << Num(a.canvas.gsd_m * 1000) << " mm per pixel.</p>";
  if (!j["images"]["left_out"].empty()) {
    h << "<table><tr><th>image</th><th>left out because</th></tr>";
    for (const auto& im : j["images"]["left_out"]) {
      h << "<tr><td>" << Escape(im["path"].get<std::string>()) << "</td><td>"
        << Escape(im["reason"].get<std::string>()) << "</td></tr>";
    }
    h << "</table>";
  }
  h << "<p>Footprints, coloured by strip:</p>" << FootprintMap(*r.survey, a);

  h << "<h2>Matching</h2><table><tr><th>pairs</th><th>planned</th><th>matched</th><th>used</th></tr>";
  for (const auto& [kind, s] : j["pairs"].items()) {
    h << "<tr><td>" << kind << "</td><td>" << s["planned"] << "</td><td>" << s["matched"]
      << "</td><td>" << s["used"] << "</td></tr>";
  }
  h << "</table><p>" << a.loop_closures << " cross-strip pairs admitted as loop closures.</p>";

  h << "<h2>Alignment</h2><table><tr><th>level</th><th>problems</th><th>residuals</th>"
    << "<th>iterations</th><th>time</th><th>result</th></tr>";
  for (const SolverSummary& s : a.solver) {
    h << "<tr><td>" << Escape(s.level) << "</td><td>" << s.problems << "</td><td>" << s.residuals
      << "</td><td>" << s.iterations << "</td><td>" << Num(s.seconds, 3) << " s</td><td>"
      << Escape(s.termination) << "</td></tr>";
  }
  h << "</table>";
  std::vector<double> rms;
  std::map<int, std::map<int, std::pair<double, int>>> pair_error;
  for (const PairResidual& p : a.pairs) {
    if (!p.used) continue;
    rms.push_back(p.rms_px);
    for (int image : {p.a, p.b}) {
      auto& cell = pair_error[a.images[image].strip][a.images[image].order];
      cell.first += p.rms_px;
      cell.second += 1;
    }
  }
  h << "<p>Residual of the used pairs after the final solve (RMS per pair, canvas pixels):</p>"
    << Histogram(rms, "px");
  std::map<int, std::map<int, double>> along;
  for (const auto& [strip, orders] : pair_error) {
    for (const auto& [order, cell] : orders) along[strip][order] = cell.first / cell.second;
  }
  h << "<p>Mean pair residual along each strip:</p>" << AlongStrips(along, "px");
  if (r.truth) {
    const RegistrationReport& t = *r.truth;
    h << "<p>Against the synthetic ground truth: registration error median "
      << Num(t.registration.median_px) << " px, 95th percentile " << Num(t.registration.p95_px)
      << " px, max " << Num(t.registration.max_px) << " px; absolute median "
      << Num(t.absolute.median_px) << " px; largest drift "
      << Num(t.max_drift_slope_px_per_100_frames) << " px per 100 frames.</p>";
    std::map<int, std::map<int, std::pair<double, int>>> sums;
    for (const ImageError& e : t.per_image) {
      if (!e.placed) continue;
      auto& cell = sums[e.strip][e.order];
      cell.first += e.mean_px;
      cell.second += 1;
    }
    std::map<int, std::map<int, double>> truth_along;
    for (const auto& [strip, orders] : sums) {
      for (const auto& [order, cell] : orders) truth_along[strip][order] = cell.first / cell.second;
    }
    h << "<p>Registration error against the truth along each strip:</p>"
      << AlongStrips(truth_along, "px");
  }

  h << "<h2>Cracks</h2>";
  if (r.cracks.is_null()) {
    h << "<p>Crack detection did not run.</p>";
  } else {
    h << "<table>";
    for (const auto& [key, value] : r.cracks.items()) {
      if (value.is_object() || value.is_array()) continue;
      h << "<tr><td>" << Escape(key) << "</td><td>" << Escape(value.dump()) << "</td></tr>";
    }
    h << "</table>";
    if (r.cracks.contains("density_legend")) {
      const auto& legend = r.cracks["density_legend"];
      h << "<p>Density legend:</p><svg width=\"400\" height=\"40\"><defs><linearGradient "
        << "id=\"density\">";
      const auto& stops = legend["colours"];
      for (size_t i = 0; i < stops.size(); ++i) {
        h << "<stop offset=\"" << (stops.size() > 1 ? 100.0 * i / (stops.size() - 1) : 0)
          << "%\" stop-color=\"" << Escape(stops[i].get<std::string>()) << "\"/>";
      }
      h << "</linearGradient></defs><rect width=\"400\" height=\"20\" fill=\"url(#density)\"/>"
        << "<text x=\"0\" y=\"36\" font-size=\"12\">" << Escape(legend.value("min", "0"))
        << "</text><text x=\"300\" y=\"36\" font-size=\"12\">"
        << Escape(legend.value("max", "")) << "</text></svg>";
    }
  }
  h << "<p style=\"color:#777;margin-top:32px\">Written by soffit; the same figures are in "
    << "report.json.</p></body></html>\n";
  return h.str();
}

Status WriteReport(const RunReport& report, const std::filesystem::path& dir) {
  SOFFIT_RETURN_IF_ERROR(WriteFileAtomically(dir / "report.json", ReportJson(report).dump(2) + "\n"));
  return WriteFileAtomically(dir / "report.html", ReportHtml(report));
}

}  // namespace soffit
