"""The plant process: robots' dynamics driven by their agents' commands (`dgvf plant`)."""
