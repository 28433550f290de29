"""What a run shows a person: tables (:mod:`~pipeline.report.tables`), the QC figures of each sequence
(:mod:`~pipeline.report.figures`), the run's overview figure and the HTML page (:mod:`~pipeline.report.html`)."""
