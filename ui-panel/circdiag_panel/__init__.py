"""circdiag panel: one PyQt5 widget core for the AXIS tab and the Probe Basic user tab.

results  -- reading a results folder defensively (no Qt)
trace    -- measured traces per angle from a capture CSV (numpy, no Qt)
widgets  -- indicator, polar plot, trend plot (Qt)
panel    -- CircDiagPanel, the whole panel (Qt)
"""
