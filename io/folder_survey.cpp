// LoadFolderSurvey (declared in io/survey_json.h): the pose-less input form.
#include <algorithm>
#include <cctype>
#include <fstream>
#include <map>
#include <sstream>

#include "io/image_check.h"
#include "io/survey_json.h"

namespace soffit {
namespace {

bool IsImageFile(const std::filesystem::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".jpg" || ext == ".jpeg" || ext == ".png" || ext == ".tif" || ext == ".tiff" ||
         ext == ".exr" || ext == ".pgm" || ext == ".ppm" || ext == ".pnm";
}

bool ParseInt(const std::string& text, int* out) {
  std::istringstream ss(text);
  ss >> *out;
  return !ss.fail() && ss.eof();
}

std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t\r") - b + 1);
}

struct LayoutRow {
  std::string path;
  int strip;
  int order;
  std::string camera;  // the camera column's name; empty without the column
  int line = 0;        // for errors
};

// A camera name: what the column says, so that it can be the survey camera's id as it is.
bool IsCameraName(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](unsigned char c) {
    return std::isalnum(c) || c == '_' || c == '-' || c == '.';
  });
}

Result<std::vector<LayoutRow>> ReadLayout(const std::filesystem::path& csv) {
  std::ifstream in(csv);
  if (!in) return Status::NotFound(csv.string() + ": cannot open strip layout");
  std::vector<LayoutRow> rows;
  std::string line;
  int line_no = 0;
  size_t columns = 0;  // 3, or 4 with the camera column; set by the first line read
  while (std::getline(in, line)) {
    ++line_no;
    if (Trim(line).empty() || Trim(line)[0] == '#') continue;
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) cells.push_back(Trim(cell));
    if (!line.empty() && Trim(line).back() == ',') cells.push_back("");  // an empty last cell
    const std::string where = csv.string() + ": line " + std::to_string(line_no) + ": ";
    if (columns == 0 && (cells.size() == 3 || cells.size() == 4)) columns = cells.size();
    if (cells.size() != columns) {
      return Status::Invalid(where + (columns == 4 ? "expected path,strip,order,camera"
                                                   : "expected path,strip,order"));
    }
    LayoutRow row{cells[0], 0, 0, columns == 4 ? cells[3] : "", line_no};
    const bool numeric = ParseInt(cells[1], &row.strip) && ParseInt(cells[2], &row.order);
    if (!numeric) {
      if (rows.empty() && line_no == 1) continue;  // a header line
      return Status::Invalid(where + "strip and order must be integers");
    }
    if (row.strip < 0 || row.order < 0) return Status::Invalid(where + "strip and order must be >= 0");
    if (columns == 4 && !IsCameraName(row.camera)) {
      return Status::Invalid(where +
                             "camera: must be a name of letters, digits, '_', '-' or '.', got \"" +
                             row.camera + "\"");
    }
    rows.push_back(row);
  }
  if (rows.empty()) return Status::Invalid(csv.string() + ": no images listed");
  return rows;
}

}  // namespace

Result<Survey> LoadFolderSurvey(const std::filesystem::path& folder, int strips,
                                const std::filesystem::path& layout_csv) {
  std::error_code ec;
  if (!std::filesystem::is_directory(folder, ec)) {
    return Status::NotFound(folder.string() + ": no such folder");
  }
  std::vector<LayoutRow> rows;
  if (!layout_csv.empty()) {
    Result<std::vector<LayoutRow>> layout = ReadLayout(layout_csv);
    if (!layout.ok()) return layout.status();
    rows = std::move(*layout);
  } else {
    if (strips < 1) return Status::Invalid("--strips: must be at least 1, got " + std::to_string(strips));
    std::vector<std::string> names;
    for (const auto& entry : std::filesystem::directory_iterator(folder, ec)) {
      if (entry.is_regular_file() && IsImageFile(entry.path())) {
        names.push_back(entry.path().filename().string());
      }
    }
    std::sort(names.begin(), names.end());
    if (names.empty()) return Status::Invalid(folder.string() + ": no image files in folder");
    if (static_cast<int>(names.size()) < strips) {
      return Status::Invalid("--strips: " + std::to_string(strips) + " strips but only " +
                             std::to_string(names.size()) + " images in " + folder.string());
    }
    // Equal runs in name order; the first strips take one extra image when it does not divide.
    const size_t per = names.size() / strips, extra = names.size() % strips;
    size_t next = 0;
    for (int s = 0; s < strips; ++s) {
      const size_t count = per + (static_cast<size_t>(s) < extra ? 1 : 0);
      for (size_t k = 0; k < count; ++k) {
        rows.push_back({names[next++], s, static_cast<int>(k), "", 0});
      }
    }
  }

  Survey survey;
  survey.manifest = folder;
  survey.name = folder.filename().string();
  // Without the camera column, one camera per image size; with it, one per name, whose
  // images must then share one size (a camera has one sensor).
  std::map<std::pair<int, int>, int> camera_of_size;
  std::map<std::string, int> camera_of_name;
  for (const LayoutRow& row : rows) {
    SurveyImage im;
    im.path = row.path;
    im.file = std::filesystem::path(row.path).is_absolute() ? std::filesystem::path(row.path)
                                                            : folder / row.path;
    im.strip = row.strip;
    im.order = row.order;
    Result<std::pair<int, int>> size = ReadImageSize(im.file);
    if (!size.ok()) return size.status();
    const int next = static_cast<int>(survey.cameras.size());
    int camera = next;
    bool fresh = true;
    if (row.camera.empty()) {
      const auto [it, added] = camera_of_size.emplace(*size, next);
      camera = it->second, fresh = added;
    } else {
      const auto [it, added] = camera_of_name.emplace(row.camera, next);
      camera = it->second, fresh = added;
    }
    if (!fresh) {
      const Camera& c = survey.cameras[camera];
      if (c.width != size->first || c.height != size->second) {
        return Status::Invalid(layout_csv.string() + ": line " + std::to_string(row.line) +
                               ": camera: " + row.path + " is " + std::to_string(size->first) +
                               "x" + std::to_string(size->second) + " but camera \"" + c.id +
                               "\" is " + std::to_string(c.width) + "x" + std::to_string(c.height));
      }
    }
    if (fresh) {
      Camera c;
      c.id = row.camera.empty() ? "camera" + std::to_string(next) : row.camera;
      c.width = size->first;
      c.height = size->second;
      c.cx = (c.width - 1) / 2.0;
      c.cy = (c.height - 1) / 2.0;
      survey.cameras.push_back(c);
    }
    im.camera = camera;
    survey.images.push_back(std::move(im));
  }
  SOFFIT_RETURN_IF_ERROR(ValidateSurvey(survey));
  return survey;
}

}  // namespace soffit
