from setuptools import find_packages, setup

package_name = "hop_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="hop stack maintainers",
    maintainer_email="maintainers@hop-stack.org",
    description="Hopping-rover simulator and the hop command-line tool.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "hop = hop_sim.cli:main",
            "recorder = hop_sim.ros.recorder:main",
            "simulator = hop_sim.ros.simulator_node:main",
        ],
    },
)
