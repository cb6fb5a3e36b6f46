"""The valve-turning task (paper Section VII): its scenes, the operator's plan, the trials and
the experiment of methods x trials, its metrics and figures."""
