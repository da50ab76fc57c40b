"""Files at the boundary, one idea a module: which paths may be read and written
(:mod:`~tagbert.files.rules`), writing them so a reader never sees half a file
(:mod:`~tagbert.files.atomic`) and naming the output when that fails
(:mod:`~tagbert.files.write_errors`), the inputs shipped inside the package
(:mod:`~tagbert.files.bundled`), the cache folder (:mod:`~tagbert.files.cache`) and the JSON-lines
logs (:mod:`~tagbert.files.jsonl`). No heavy imports: the config loader uses these too."""
