// Apollonian generator: see include/crushdem/packing/apollonian.hpp
