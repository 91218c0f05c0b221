#pragma once
// The server's metrics registry and its Prometheus text exposition (format 0.0.4), which
// GET /metrics returns (docs/operations.md lists every metric). Debian 12 packages no Prometheus
// client library for C++, and the format is a few lines of text per series, so it is written here.
//
// Thread-safe: any thread counts and observes; the service thread renders the text.
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace lensroom::server {

using MetricLabels = std::vector<std::pair<std::string, std::string>>;

class Metrics {
 public:
  enum class Type { Counter, Gauge, Histogram };
  // Declares a family; a series of an undeclared family is a programming error (std::logic_error).
  void declare(const std::string& name, Type type, const std::string& help,
               std::vector<double> bucketBounds = {});

  void add(const std::string& name, const MetricLabels& labels = {}, double by = 1.0);
  void set(const std::string& name, const MetricLabels& labels, double value);
  void set(const std::string& name, double value) { set(name, {}, value); }
  void observe(const std::string& name, const MetricLabels& labels, double value);
  void observe(const std::string& name, double value) { observe(name, {}, value); }
  // The value of a counter or gauge series (0 when it has none yet); tests read through it.
  double value(const std::string& name, const MetricLabels& labels = {}) const;

  // Every family in name order, each series in label order.
  std::string text() const;

  // Bucket bounds for times in seconds: 1 ms to 30 s.
  static std::vector<double> secondsBuckets();

 private:
  struct Series {
    double value = 0;
    std::vector<std::uint64_t> buckets;  // histograms: per bound, not cumulative
    double sum = 0;
    std::uint64_t count = 0;
  };
  struct Family {
    Type type = Type::Counter;
    std::string help;
    std::vector<double> bounds;
    std::map<MetricLabels, Series> series;
  };
  Family& family(const std::string& name, Type type);

  mutable std::mutex mutex_;
  std::map<std::string, Family> families_;
};

// A label value as the text format quotes it: backslash, double quote and newline escaped.
std::string escapeLabelValue(const std::string& v);

// The process's resident set size in bytes (/proc/self/statm); 0 where it cannot be read.
std::uint64_t residentMemoryBytes();

}  // namespace lensroom::server
