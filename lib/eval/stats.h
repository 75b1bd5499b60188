// Summaries of a sample of errors or scores: median and percentiles by linear interpolation
// between order statistics (the "type 7" definition of R and NumPy). Thread-safety: pure.
#pragma once

#include <vector>

namespace hs {

struct SampleSummary {
  int count = 0;
  double mean = 0, median = 0, p10 = 0, p90 = 0, min = 0, max = 0;
};

// q in [0, 1]; NaN for an empty sample.
double Quantile(std::vector<double> values, double q);
SampleSummary Summarize(const std::vector<double>& values);

}  // namespace hs
