#include "tools/viewer/viewer_page.h"

#include <cstdio>
#include <cstdlib>
#include <system_error>

#include <nlohmann/json.hpp>

#include "io/atomic_file.h"

namespace soffit {
namespace {

namespace fs = std::filesystem;

// The page's script and style; the data (layers, footprints, geometry) goes in as JSON.
constexpr const char* kPageHead = R"HTML(<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>@TITLE@</title>
<style>
  html, body { margin: 0; height: 100%; background: #1d1f21; color: #e8e8e8;
               font: 13px/1.4 system-ui, sans-serif; }
  #viewer { position: absolute; inset: 0 0 0 0; }
  #overlay { position: absolute; inset: 0; pointer-events: none; }
  #panel { position: absolute; top: 48px; left: 8px; background: rgba(20, 22, 24, 0.85);
           padding: 8px 10px; border-radius: 4px; z-index: 10; }
  #panel h1 { font-size: 14px; margin: 0 0 6px; }
  #panel label { display: block; cursor: pointer; }
  #status { position: absolute; bottom: 8px; left: 8px; z-index: 10;
            background: rgba(20, 22, 24, 0.85); padding: 4px 8px; border-radius: 4px; }
  #scalebar { display: inline-block; height: 6px; border: 2px solid #fff; border-top: 0;
              margin-right: 6px; vertical-align: middle; }
</style>
<script src="openseadragon/openseadragon.min.js"></script>
</head><body>
<div id="viewer"></div>
<svg id="overlay"><g id="footprints" display="none"></g><g id="seams" display="none"></g></svg>
<div id="panel"><h1>@TITLE@</h1><div id="toggles"></div></div>
<div id="status"><span id="scalebar"></span><span id="scaletext"></span>
  &nbsp; <span id="cursor">u -, v -</span></div>
<script>
const soffit = @DATA@;
)HTML";

constexpr const char* kPageScript = R"JS(
const strip_colours = ['#e6194b', '#3cb44b', '#4363d8', '#f58231', '#911eb4', '#46f0f0',
                       '#f032e6', '#bcf60c', '#fabebe', '#008080'];
function dzi(l) {
  return {Image: {xmlns: 'http://schemas.microsoft.com/deepzoom/2008', Url: l.url,
                  Format: l.format, Overlap: String(l.overlap), TileSize: String(l.tile_size),
                  Size: {Width: String(l.width), Height: String(l.height)}}};
}
const viewer = OpenSeadragon({
  id: 'viewer', prefixUrl: 'openseadragon/images/', showNavigator: true,
  crossOriginPolicy: false, maxZoomPixelRatio: 4,
  // The WebGL drawer blends as if textures were premultiplied; overlay tiles (the crack mask,
  // the heatmap) are straight alpha, so their transparent pixels would add their colour.
  drawerOptions: {webgl: {unpackWithPremultipliedAlpha: true}},
  tileSources: soffit.layers.map(l => ({tileSource: dzi(l), opacity: l.visible ? l.opacity : 0}))
});
window.viewer = viewer;
window.soffit = soffit;
window.soffitErrors = [];
viewer.addHandler('open-failed', e => window.soffitErrors.push('open failed: ' + e.message));
viewer.addHandler('tile-load-failed', e => window.soffitErrors.push('tile failed: ' + e.tile.getUrl()));

const svgns = 'http://www.w3.org/2000/svg';
function polygonPath(points) {
  return points.map((p, i) => (i ? 'L' : 'M') + p[0].toFixed(1) + ' ' + p[1].toFixed(1)).join(' ') + ' Z';
}
const footprints = document.getElementById('footprints');
for (const f of soffit.footprints) {
  const path = document.createElementNS(svgns, 'path');
  path.setAttribute('d', polygonPath(f.polygon));
  path.setAttribute('fill', 'none');
  path.setAttribute('stroke', strip_colours[((f.strip % 10) + 10) % 10]);
  path.setAttribute('stroke-width', '1.5');
  path.setAttribute('vector-effect', 'non-scaling-stroke');
  const title = document.createElementNS(svgns, 'title');
  title.textContent = f.path + ' (strip ' + f.strip + ')';
  path.appendChild(title);
  footprints.appendChild(path);
}
const seams = document.getElementById('seams');
for (const s of soffit.seams) {
  const path = document.createElementNS(svgns, 'path');
  path.setAttribute('d', s.map((p, i) => (i ? 'L' : 'M') + p[0] + ' ' + p[1]).join(' '));
  path.setAttribute('fill', 'none');
  path.setAttribute('stroke', '#ffff00');
  path.setAttribute('stroke-width', '1');
  path.setAttribute('vector-effect', 'non-scaling-stroke');
  seams.appendChild(path);
}

// Toggles: one per layer, then the overlays.
const toggles = document.getElementById('toggles');
function addToggle(id, label, checked, onChange) {
  const row = document.createElement('label');
  const box = document.createElement('input');
  box.type = 'checkbox';
  box.id = 'toggle-' + id;
  box.checked = checked;
  box.addEventListener('change', () => onChange(box.checked));
  row.appendChild(box);
  row.appendChild(document.createTextNode(' ' + label));
  toggles.appendChild(row);
}
soffit.layers.forEach((l, i) => addToggle(l.id, l.label, l.visible, on => {
  const item = viewer.world.getItemAt(i);
  if (item) item.setOpacity(on ? l.opacity : 0);
}));
addToggle('footprints', 'Image footprints', false,
          on => footprints.setAttribute('display', on ? 'inline' : 'none'));
if (soffit.seams.length) {
  addToggle('seams', 'Seams', false, on => seams.setAttribute('display', on ? 'inline' : 'none'));
}

// Canvas pixels -> screen: one affine map, refreshed whenever the view moves.
function update() {
  const item = viewer.world.getItemAt(0);
  if (!item) return;
  const p0 = item.imageToViewerElementCoordinates(new OpenSeadragon.Point(0, 0));
  const p1 = item.imageToViewerElementCoordinates(new OpenSeadragon.Point(1000, 0));
  const scale = (p1.x - p0.x) / 1000;  // screen px per canvas px
  const transform = 'translate(' + p0.x + ',' + p0.y + ') scale(' + scale + ')';
  footprints.setAttribute('transform', transform);
  seams.setAttribute('transform', transform);
  // Scale bar: the round length in millimetres closest to 120 screen pixels.
  const mm_per_screen_px = soffit.gsd_mm / scale;
  const target = 120 * mm_per_screen_px;
  const pow = Math.pow(10, Math.floor(Math.log10(target)));
  let nice = pow;
  for (const m of [1, 2, 5, 10]) if (m * pow <= target) nice = m * pow;
  document.getElementById('scalebar').style.width = (nice / mm_per_screen_px).toFixed(0) + 'px';
  document.getElementById('scaletext').textContent =
      nice >= 1000 ? (nice / 1000) + ' m' : nice >= 10 ? (nice / 10) + ' cm' : nice + ' mm';
}
viewer.addHandler('open', update);
viewer.addHandler('animation', update);
viewer.addHandler('update-viewport', update);
viewer.addHandler('resize', update);

new OpenSeadragon.MouseTracker({
  element: viewer.element,
  moveHandler: e => {
    const item = viewer.world.getItemAt(0);
    if (!item) return;
    const p = item.viewerElementToImageCoordinates(e.position);
    const u = soffit.u_min_m + p.x * soffit.gsd_mm / 1000;
    const v = soffit.v_min_m + p.y * soffit.gsd_mm / 1000;
    document.getElementById('cursor').textContent = 'u ' + u.toFixed(3) + ' m, v ' + v.toFixed(3) + ' m';
  }
});
</script></body></html>
)JS";

std::string ReplaceAll(std::string s, const std::string& from, const std::string& to) {
  for (size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size())) {
    s.replace(at, from.size(), to);
  }
  return s;
}

std::string HtmlEscape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '&': out += "&amp;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

Status CopyTree(const fs::path& from, const fs::path& to) {
  std::error_code ec;
  fs::create_directories(to, ec);
  if (ec) return Status::IoError(to.string() + ": cannot create folder: " + ec.message());
  fs::copy(from, to, fs::copy_options::recursive | fs::copy_options::overwrite_existing, ec);
  if (ec) return Status::IoError(to.string() + ": cannot copy OpenSeadragon: " + ec.message());
  return Status::Ok();
}

}  // namespace

std::string ViewerHtml(const ViewerPage& page) {
  nlohmann::json data = {{"gsd_mm", page.gsd_mm}, {"u_min_m", page.u_min_m},
                         {"v_min_m", page.v_min_m}};
  nlohmann::json layers = nlohmann::json::array();
  for (const ViewerLayer& l : page.layers) {
    layers.push_back({{"id", l.id}, {"label", l.label}, {"url", l.files_url},
                      {"width", l.width}, {"height", l.height}, {"tile_size", l.tile_size},
                      {"overlap", l.overlap}, {"format", l.format}, {"opacity", l.opacity},
                      {"visible", l.visible}});
  }
  data["layers"] = layers;
  nlohmann::json footprints = nlohmann::json::array();
  for (const ViewerFootprint& f : page.footprints) {
    nlohmann::json poly = nlohmann::json::array();
    for (const Eigen::Vector2d& p : f.polygon) poly.push_back({std::round(p.x() * 10) / 10, std::round(p.y() * 10) / 10});
    footprints.push_back({{"image", f.image}, {"strip", f.strip}, {"path", f.path},
                          {"polygon", poly}});
  }
  data["footprints"] = footprints;
  nlohmann::json seams = nlohmann::json::array();
  for (const auto& s : page.seams) {
    nlohmann::json line = nlohmann::json::array();
    for (const Eigen::Vector2d& p : s) line.push_back({p.x(), p.y()});
    seams.push_back(line);
  }
  data["seams"] = seams;
  // "</" inside a <script> would end it early; JSON allows the escaped form.
  const std::string json = ReplaceAll(data.dump(), "</", "<\\/");
  std::string html = ReplaceAll(kPageHead, "@TITLE@", HtmlEscape(page.title));
  html = ReplaceAll(html, "@DATA@", json);
  return html + kPageScript;
}

Status WriteViewer(const ViewerPage& page, const fs::path& viewer_dir,
                   const fs::path& openseadragon_dir) {
  std::error_code ec;
  fs::create_directories(viewer_dir, ec);
  if (ec) return Status::IoError(viewer_dir.string() + ": cannot create folder: " + ec.message());
  if (!fs::is_regular_file(openseadragon_dir / "openseadragon.min.js", ec)) {
    return Status::NotFound(openseadragon_dir.string() +
                            ": no openseadragon.min.js (run tools/quickstart.sh to install it)");
  }
  SOFFIT_RETURN_IF_ERROR(CopyTree(openseadragon_dir, viewer_dir / "openseadragon"));
  return WriteFileAtomically(viewer_dir / "index.html", ViewerHtml(page));
}

Result<fs::path> FindOpenSeadragon() {
  std::error_code ec;
  if (const char* env = std::getenv("SOFFIT_OPENSEADRAGON"); env != nullptr && *env) {
    const fs::path p(env);
    if (fs::is_regular_file(p / "openseadragon.min.js", ec)) return p;
    return Status::NotFound(std::string("SOFFIT_OPENSEADRAGON=") + env +
                            ": no openseadragon.min.js there");
  }
  const fs::path installed =
      fs::path(SOFFIT_SOURCE_DIR) / "node_modules" / "openseadragon" / "build" / "openseadragon";
  if (fs::is_regular_file(installed / "openseadragon.min.js", ec)) return installed;
  return Status::NotFound(installed.string() +
                          ": OpenSeadragon is not installed (tools/quickstart.sh runs npm ci; "
                          "or set SOFFIT_OPENSEADRAGON to its build folder)");
}

}  // namespace soffit
