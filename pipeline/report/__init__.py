"""What a run shows a person: the QC figures of each sequence (:mod:`~pipeline.report.figures`)."""
