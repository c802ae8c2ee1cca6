"""Assets: the human pack, occluder objects (pool, wheels, procedural, urban props), scenario packs, splits."""
