"""Report: figures (``figures``) and the self-contained HTML page (``html``)."""
