"""Evaluation of any policy over terrain suites: episodes, backends, records, reports, plots
and benchmarks (``bert-crawl evaluate``, ``bert-crawl bench``)."""
