// Order statistics of a sample: the project's one median and one percentile.
#pragma once

#include <vector>

namespace spade {

// Median of the values (taken by value: reordered in place). With x_0 ≤ … ≤ x_{N−1}:
//   N odd:  x_{(N−1)/2}
//   N even: (x_{N/2−1} + x_{N/2}) / 2   (NumPy's np.median)
// Throws spade::Error when values is empty. O(N) (nth_element), not a full sort.
double Median(std::vector<double> values);

// Percentile by NumPy's default rule (np.percentile, method="linear"), percent in [0, 100]. With
// x_0 ≤ … ≤ x_{N−1}, position p = (percent / 100)·(N − 1), i = ⌊p⌋, t = p − i:
//   P = x_i + (x_{i+1} − x_i)·t     (x_{i+1} = x_i when i = N − 1)
// evaluated as NumPy's _lerp does, from the upper end when t ≥ 0.5: x_{i+1} − (x_{i+1} − x_i)·(1 − t), so the
// result is bit-identical to NumPy's. Throws spade::Error when values is empty or percent is outside [0, 100].
double Percentile(std::vector<double> values, double percent);

}  // namespace spade
