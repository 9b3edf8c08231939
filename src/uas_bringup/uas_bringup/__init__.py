"""The system assembled: scenarios, the process launcher, run monitor, batch simulation and campaigns."""
