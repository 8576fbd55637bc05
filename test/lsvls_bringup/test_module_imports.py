"""The import structure of the project, read from the source (``ast``, every import
statement including those inside functions): no cycle among the project's modules, the
report modules import no ROS, matplotlib is imported by ``figures`` only.
"""

import ast
from pathlib import Path
import subprocess
import sys

SRC = Path(__file__).resolve().parents[2] / 'src'
REPORT_MODULES = ('run_data', 'run_evaluation', 'figures', 'report_markdown', 'report')


def _project_modules() -> dict[str, Path]:
    out = {}
    for init in sorted(SRC.glob('*/*/__init__.py')):
        for path in init.parent.rglob('*.py'):
            parts = path.relative_to(init.parent.parent).with_suffix('').parts
            out['.'.join(parts[:-1] if parts[-1] == '__init__' else parts)] = path
    return out


def _imports(path: Path) -> set[str]:
    """Every module name an import statement of ``path`` names (absolute imports)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names.add(node.module)
            names.update(f'{node.module}.{alias.name}' for alias in node.names)
    return names


def _graph() -> dict[str, set[str]]:
    modules = _project_modules()
    return {name: {m for m in _imports(path) if m in modules and m != name}
            for name, path in modules.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    out.append(sorted(component))
    return out


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({'a': {'b'}, 'b': {'c'}, 'c': {'a'}, 'd': {'a'}}) == [['a', 'b', 'c']]
    assert _cycles({'a': {'b'}, 'b': set()}) == []


def test_no_import_cycle_among_the_project_modules():
    graph = _graph()
    assert 'lsvls_bringup.report' in graph and graph['lsvls_bringup.report']
    assert len(graph) > 100
    assert not _cycles(graph)


def _is_ros(name: str) -> bool:
    top = name.split('.')[0]
    return top in ('rclpy', 'lsvls_ros') or top.endswith(('_msgs', '_interfaces'))


def test_report_modules_import_no_ros():
    modules = _project_modules()
    for short in REPORT_MODULES:
        name = f'lsvls_bringup.{short}'
        ros = {m for m in _imports(modules[name]) if _is_ros(m)}
        assert not ros, (name, ros)


def test_matplotlib_only_in_figures():
    importers = {name for name, path in _project_modules().items()
                 if name.startswith('lsvls_bringup.')
                 and any(m.split('.')[0] == 'matplotlib' for m in _imports(path))}
    assert importers == {'lsvls_bringup.figures'}


def test_importing_the_report_loads_no_ros_and_no_matplotlib():
    code = ('import sys\n'
            + ''.join(f'import lsvls_bringup.{m}\n' for m in REPORT_MODULES)
            + "print(' '.join(sorted({m.split('.')[0] for m in sys.modules})))")
    loaded = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            check=True).stdout.split()
    assert not [m for m in loaded if _is_ros(m) or m == 'matplotlib'], loaded
