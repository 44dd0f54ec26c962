// Streaming size-threshold counting: see include/crushdem/packing/apollonian_count.hpp
