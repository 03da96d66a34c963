"""Headless notebook execution and the HTML report."""
