#pragma once
// Label tables from files (formats: renderer/core/label_table.h), and the ones found beside a
// volume. Errors throw LabelTableError naming the file (and the line, for text tables).
#include <filesystem>
#include <vector>

#include "renderer/core/label_table.h"

namespace lensroom {

// One file, its format from its name and contents (detectLabelFormat).
LabelTable loadLabelTable(const std::filesystem::path& file);
// Several, merged in order (mergeLabelTable: the first to name or colour an id wins).
LabelTable loadLabelTables(const std::vector<std::filesystem::path>& files);

// The names tried beside a volume, in order: for X.nii.gz (or X.nii) X.nii.lut, X.nii.txt, then
// X.lut, X.txt, X.ctbl; for another file Y.ext (".gz" dropped first) Y.ext.lut, Y.ext.txt, Y.lut,
// Y.txt, Y.ctbl; for a directory D, D.lut, D.txt, D.ctbl beside it.
std::vector<std::filesystem::path> labelFileCandidates(const std::filesystem::path& volume);
// Those candidates that exist as regular files.
std::vector<std::filesystem::path> labelFilesBeside(const std::filesystem::path& volume);

}  // namespace lensroom
