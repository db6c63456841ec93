"""Static HTML reports for a comparison, a check run or a study (``html``)."""
