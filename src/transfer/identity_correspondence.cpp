#include <string>

#include "dtx/error.h"
#include "dtx/transfer.h"

namespace dtx {

Correspondence identity_correspondence(const TriMesh& source, const TriMesh& target) {
  const std::string where = "identity_correspondence: ";
  if (source.V.rows() != target.V.rows())
    throw CorrespondenceError(where + "source has " + std::to_string(source.V.rows()) +
                              " vertices, target " + std::to_string(target.V.rows()) +
                              "; self-transfer needs the same mesh layout (give markers otherwise)");
  if (source.F.rows() != target.F.rows())
    throw CorrespondenceError(where + "source has " + std::to_string(source.F.rows()) +
                              " triangles, target " + std::to_string(target.F.rows()) +
                              "; self-transfer needs the same mesh layout (give markers otherwise)");
  for (Eigen::Index f = 0; f < source.F.rows(); ++f)
    if (source.F.row(f) != target.F.row(f))
      throw CorrespondenceError(where + "triangle " + std::to_string(f) + " differs (source " +
                                std::to_string(source.F(f, 0)) + " " + std::to_string(source.F(f, 1)) +
                                " " + std::to_string(source.F(f, 2)) + ", target " +
                                std::to_string(target.F(f, 0)) + " " + std::to_string(target.F(f, 1)) +
                                " " + std::to_string(target.F(f, 2)) + ")");
  Correspondence pairs(static_cast<std::size_t>(source.F.rows()));
  for (std::size_t f = 0; f < pairs.size(); ++f) pairs[f] = {static_cast<int>(f), static_cast<int>(f)};
  return pairs;
}

}  // namespace dtx
