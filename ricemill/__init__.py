"""Shared utilities below the three packages (ricepsd, ricedem and pipelines may all import it;
it imports none of them): the job runner for batches and sweeps (:mod:`ricemill.jobs`)."""
