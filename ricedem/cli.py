import click

@click.group()
def main():
    """ricedem: DEM simulation of a rice mill (work in progress)."""
