"""ricedem package."""
