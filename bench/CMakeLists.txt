# Google Benchmark kernels; whole-run benchmarks are scripts beside them.
