// Internal to lib/uncertainty: groups of inputs connected by non-zero covariances (a joint block,
// a chain of correlation coefficients). The Welch–Satterthwaite rule (gum.cpp) treats a group as
// one component; Monte Carlo (monte_carlo.cpp) samples a group jointly.
#pragma once

#include <Eigen/Core>
#include <numeric>
#include <string>
#include <vector>

namespace tracemet::uncertainty {

// Connected components of the graph "i–j if covariance(i, j) != 0 (or i and j are components of
// the same joint block, when `blocks` is given: block name per input, "" for scalars)", each
// sorted ascending, in order of their smallest index.
inline std::vector<std::vector<int>> correlated_groups(
    const Eigen::MatrixXd& covariance, const std::vector<std::string>* blocks = nullptr) {
  const int n = static_cast<int>(covariance.rows());
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  };
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      if (covariance(i, j) != 0.0 || covariance(j, i) != 0.0 ||
          (blocks && !(*blocks)[i].empty() && (*blocks)[i] == (*blocks)[j]))
        parent[find(j)] = find(i);
  std::vector<std::vector<int>> groups;
  std::vector<int> group_of_root(n, -1);
  for (int i = 0; i < n; ++i) {
    const int root = find(i);
    if (group_of_root[root] < 0) {
      group_of_root[root] = static_cast<int>(groups.size());
      groups.emplace_back();
    }
    groups[group_of_root[root]].push_back(i);
  }
  return groups;
}

}  // namespace tracemet::uncertainty
